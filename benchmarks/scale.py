"""Training throughput over devices and processes: env steps/s and gradient updates/s of a
training chunk, as ratios to one device.

Usage: ``python -m benchmarks.scale [--out results/scale.json] [--algos seac ppo]
[--devices 1 2 4] [--processes 1 2] [--seeds 4] [--chunks 3] [--process-iterations 4] [--tiny]``.

Layouts measured, each in a fresh process so that they meet the same machine:
- ``devices``: one process with as many CPU devices as the largest count asked
  (``--xla_force_host_platform_device_count``), training one agent data-parallel over
  1, 2, 4 of them (``seac_jax.data_parallel``); and ``--seeds`` members vmapped on one
  device against the same members laid out whole over the devices;
- ``processes``: P processes of one CPU device each, pinned to one core each (``taskset``)
  where there are cores enough, joined by ``jax.distributed`` (gloo), against one process
  pinned to one core.
The same chunk program is timed in every layout after one untimed chunk (compilation
included), so the ratios are of steady-state training.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time

from benchmarks.fresh_process import with_cpu_devices
from benchmarks.results_io import write_result


def _config(algo: str, tiny: bool):
    from benchmarks.smoke import tiny_training
    from seac_jax.configs import preset

    return preset("default", algo, **(tiny_training(algo) if tiny else {}))


def chunk_rates(config, devices: int, seeds: list[int] | None = None, chunks: int = 3,
                iterations: int | None = None) -> dict:
    """Steady-state env steps/s and updates/s of the run's chunk program on ``devices``
    (per member summed, with ``seeds``), and the first chunk's time (compilation included);
    chunks of ``iterations`` (default: the run's own chunk length)."""
    import jax
    import numpy as np

    from seac_jax.members import Members
    from seac_jax.plan import step_plan
    from seac_jax.programs import programs_for, run_keys

    members = Members.of(config, seeds, None) if seeds is not None else None
    programs = programs_for(config, members, devices)
    hp = programs.layout.replicate(members.hyperparams(config)[0] if members else config.hyperparams())
    key = programs.layout.replicate(run_keys(seeds if seeds is not None else config.seed)[0])
    state = programs.warmup(programs.init(key, hp), hp)
    plan = step_plan(config)
    n = np.int32(plan.chunk_iterations if iterations is None else iterations)
    t0 = time.perf_counter()
    state, _ = programs.chunk(state, hp, n)
    jax.block_until_ready(state)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(chunks):
        state, _ = programs.chunk(state, hp, n)
    jax.block_until_ready(state)
    elapsed = time.perf_counter() - t0
    count = len(members) if members else 1
    env_steps = chunks * int(n) * plan.steps_per_iteration * count
    updates_per_chunk = plan.total_updates / max(plan.iterations, 1) * int(n)
    return dict(devices=devices, members=count, first_chunk_s=first, env_steps_per_s=env_steps / elapsed,
                updates_per_s=chunks * updates_per_chunk * count / elapsed)


def _devices_worker(args) -> dict:
    """In a process with ``max(devices)`` CPU devices: every device count, then the members."""
    rows = []
    for algo in args.algos:
        config = _config(algo, args.tiny)
        for d in args.devices:
            if config.num_envs % d == 0:
                rows.append(dict(algo=algo, layout="one agent", **chunk_rates(config, d, chunks=args.chunks)))
        if args.seeds:
            seeds = list(range(args.seeds))
            for d in args.devices:
                if args.seeds % d == 0:
                    rows.append(dict(algo=algo, layout=f"{args.seeds} seeds", **chunk_rates(config, d, seeds, args.chunks)))
    return {"rows": rows}


def _process_worker(args) -> dict:
    """One of ``args.num_processes`` processes of one device each, training one agent together."""
    from seac_jax.distributed import Cluster, start

    cluster = Cluster(args.coordinator, args.num_processes, args.process_id)
    watch = start(cluster, cpu_devices=1)
    rows = []
    try:
        for algo in args.algos:
            rows.append(dict(algo=algo, layout=f"{args.num_processes} process(es) x 1 core",
                             **chunk_rates(_config(algo, args.tiny), args.num_processes, chunks=args.chunks,
                                           iterations=args.process_iterations)))
    except Exception:
        if watch is None:
            raise
        watch.failed()  # exits without finishing the watch, so the peers name this process
    return {"rows": rows}


def _spawn(argv: list[str], env: dict, cores: list[int | None]) -> list[dict]:
    """Run workers (one per entry of ``cores``, pinned where given) and read process 0's rows."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "rows.json")
        procs = []
        for i, core in enumerate(cores):
            pin = ["taskset", "-c", str(core)] if core is not None and shutil.which("taskset") else []
            extra = ["--process-id", str(i)] if len(cores) > 1 else []
            procs.append(subprocess.Popen([*pin, sys.executable, "-m", "benchmarks.scale", *argv, *extra,
                                           "--worker-out", out], env=env, stderr=subprocess.PIPE, text=True))
        errors = [p.communicate()[1] for p in procs]
        for p, err in zip(procs, errors, strict=True):
            if p.returncode != 0:
                raise RuntimeError(f"a benchmark worker failed ({p.returncode}):\n{err[-3000:]}")
        with open(out) as f:
            return json.load(f)["rows"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ratios(rows: list[dict]) -> list[dict]:
    """Each row's rates as ratios to its group's first row (one device, or one process)."""
    base: dict = {}
    for row in rows:
        kind = "seeds" if "seeds" in row["layout"] else "processes" if "process" in row["layout"] else "one agent"
        group = (row["algo"], kind)
        first = base.setdefault(group, row)
        row["env_steps_ratio"] = row["env_steps_per_s"] / first["env_steps_per_s"]
        row["updates_ratio"] = row["updates_per_s"] / first["updates_per_s"]
    return rows


def main(argv=None) -> dict:
    """Measure every layout asked and write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/scale.json")
    parser.add_argument("--algos", nargs="+", default=["seac", "ppo"], choices=["seac", "sac", "ppo", "eppo"])
    parser.add_argument("--devices", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--processes", type=int, nargs="*", default=[1, 2])
    parser.add_argument("--seeds", type=int, default=4, help="members for the seeds layouts (0: none)")
    parser.add_argument("--chunks", type=int, default=3, help="timed chunks per layout")
    parser.add_argument("--process-iterations", type=int, default=4,
                        help="iterations per timed chunk in the process layouts (collectives over gloo are slow)")
    parser.add_argument("--tiny", action="store_true", help="small networks and envs: a smoke run")
    parser.add_argument("--worker", choices=["devices", "process"], help=argparse.SUPPRESS)
    parser.add_argument("--worker-out", help=argparse.SUPPRESS)
    parser.add_argument("--coordinator", help=argparse.SUPPRESS)
    parser.add_argument("--num-processes", type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument("--process-id", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if any(d < 1 for d in args.devices) or any(p < 1 for p in args.processes) or args.seeds < 0 or args.chunks < 1:
        parser.error(f"--devices and --processes must be >= 1, --seeds >= 0 and --chunks >= 1 (got devices={args.devices}, "
                     f"processes={args.processes}, seeds={args.seeds}, chunks={args.chunks})")
    if args.worker is not None:
        result = _devices_worker(args) if args.worker == "devices" else _process_worker(args)
        if args.process_id == 0:
            with open(args.worker_out, "w") as f:
                json.dump(result, f)
        return result

    common = ["--algos", *args.algos, "--chunks", str(args.chunks), "--process-iterations", str(args.process_iterations),
              *(["--tiny"] if args.tiny else [])]
    env = with_cpu_devices(max(args.devices))
    rows = _spawn(["--worker", "devices", "--devices", *map(str, args.devices), "--seeds", str(args.seeds), *common],
                  env, [None])
    cores = os.cpu_count() or 1
    for p in args.processes:
        env = with_cpu_devices(None)
        pinned = [i if p <= cores else None for i in range(p)]
        argv = ["--worker", "process", "--num-processes", str(p), *common]
        if p > 1:
            argv += ["--coordinator", f"127.0.0.1:{_free_port()}"]
        rows += _spawn(argv, env, pinned)
    rows = _ratios(rows)
    print(f"{'algo':>5} {'layout':>26} {'devices':>7} {'env steps/s':>12} {'x':>5} {'updates/s':>10} {'x':>5} {'first chunk s':>13}")
    for r in rows:
        print(f"{r['algo']:>5} {r['layout']:>26} {r['devices']:>7} {r['env_steps_per_s']:>12.0f} {r['env_steps_ratio']:>5.2f} "
              f"{r['updates_per_s']:>10.0f} {r['updates_ratio']:>5.2f} {r['first_chunk_s']:>13.1f}")
    return write_result(args.out, {"rows": rows, "tiny": args.tiny, "chunks": args.chunks})


if __name__ == "__main__":
    main()

"""Runs the report's stages (training, evaluation, peers, throughput) and assembles report.json's data."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import jax
import numpy as np

# The library pieces the report uses.
from benchmarks import peers, race, train_throughput
from benchmarks.partial_run import PartialRun
from benchmarks.rerun import rerun_start
from benchmarks.results_io import machine_info, read_result
from benchmarks.smoke import tiny_training
from benchmarks.seeds import evaluate_seeds, train_seeds
from seac_jax import policy as policy_module
from seac_jax.algos import make_env
from seac_jax.configs import preset
from seac_jax.evaluate import traces
from seac_jax.learning_curve import first_reaching
from seac_jax.rollout import summarize

from benchmarks.report.labels import ALGOS, LABELS, PEER_ALGOS, SUCCESS_LEVELS, TASKS_FEW, TASKS_MANY

# The 100 tasks every algorithm meets (the paper's "one uniform seed"), and 1000 others.
TASKS_100_SEED = 2024
TASKS_1000_SEED = 2025
EXAMPLE_TASKS = 4
KEPT_STAGES = ("peers", "race", "python_loop", "throughput")
"""The stages after the training that a resumed run or a rerun keeps when it has them."""
# Compute energy per decision is estimated, not measured: an embedded board of the Raspberry
# Pi 4 class reaches ~13 GFLOP/s float32 at ~4 W, about 0.3 nJ per FLOP.
JOULES_PER_FLOP = 3e-10
# The paper's numbers (REFERENCE.md; read off its figures, 1.2 M steps, one env).
PAPER = {
    "seac": {"mean_return": 95.0, "median_control_steps": 3, "mean_task_time": 0.9, "model_kb": 282.5},
    "sac": {"mean_return": 92.5, "median_control_steps": 4, "mean_task_time": 0.9, "model_kb": 280.5},
    "ppo": {"mean_return": 91.0, "median_control_steps": 4, "mean_task_time": 0.9},
    "eppo": {},
}


def _task_counts(tiny: bool) -> tuple[int, int]:
    """(few, many) tasks to evaluate on: a --tiny run evaluates as many as it trains with,
    so its evaluations reuse the training's compiled program."""
    if tiny:
        episodes = tiny_training("seac")["eval_episodes"]
        return episodes, episodes
    return TASKS_FEW, TASKS_MANY


def _decision_us(pol, repeats: int = 2000) -> float:
    obs = np.zeros(11, np.float32)
    pol.act(obs)
    start = time.perf_counter()
    for _ in range(repeats):
        pol.act(obs)
    return (time.perf_counter() - start) / repeats * 1e6


def run_algorithm(algo: str, seeds: list[int], budget_s: float, out_dir: str, tiny: bool,
                  say: Callable[[str], None]) -> dict:
    """Train, evaluate and export one algorithm; every number the report needs from it."""
    config = preset("default", algo, **(tiny_training(algo) if tiny else {}))
    runs = train_seeds(config, seeds, budget_s=budget_s, progress=say)
    few, many = _task_counts(tiny)
    tasks100 = evaluate_seeds(runs, jax.random.key(TASKS_100_SEED), few)
    tasks1000 = evaluate_seeds(runs, jax.random.key(TASKS_1000_SEED), many)
    per_seed_1000 = [summarize(jax.tree.map(lambda x, i=i: x[i], tasks1000)) for i in range(len(seeds))]
    path = os.path.join(out_dir, "policies", f"{algo}.npz")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    policy_module.export(runs.state(0), path, make_env(config).params)
    pol = policy_module.load(path)
    return {
        "config": config.to_json(),
        "seeds": seeds,
        "curve": runs.curve,
        "train_wall_s": runs.wall_s,
        "stopped_by_budget": runs.stopped_by_budget,
        "compilation": runs.compilation._asdict(),
        "env_steps": runs.curve[-1]["env_steps"] if runs.curve else 0,
        "time_to": {str(level): first_reaching(runs.curve, level) for level in SUCCESS_LEVELS},
        "tasks100": {
            "control_steps": tasks100.control_steps.tolist(),
            "reached_goal": tasks100.reached_goal.tolist(),
            "task_time": tasks100.task_time.tolist(),
            "episode_return": tasks100.episode_return.tolist(),
        },
        "eval1000": per_seed_1000,
        "policy": {
            "file": os.path.relpath(path, out_dir),
            "file_bytes": os.path.getsize(path),
            "param_bytes": pol.param_bytes,
            "decision_flops": pol.decision_flops,
            "decision_us": _decision_us(pol, 200 if tiny else 2000),
        },
        "traces": traces(pol, EXAMPLE_TASKS, TASKS_100_SEED),
    }


def _benchmark_process(module: str, args: list[str], out: str | None) -> dict:
    """``python -m module`` in a process of its own; its result (also written to ``out``).

    In this process JAX has started with one CPU device (training uses one), so an in-process
    run of the env benchmark would split no envs over the cores and report less than the
    benchmark run alone (2026-12-14: 3.1 vs 7.5 M steps/s at 4 096 envs), and the scale
    benchmark needs processes with other device counts. A fresh process gets its own.
    """
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the repository
    with tempfile.TemporaryDirectory() as tmp:
        path = out or os.path.join(tmp, "result.json")
        subprocess.run([sys.executable, "-m", module, *args, "--out", os.path.abspath(path)], check=True, cwd=root)
        with open(path) as f:
            return json.load(f)


def run_throughput(tiny: bool) -> dict:
    """The env, training and scale throughput benchmarks (written to their own files too)."""
    results = {}
    if tiny:
        results["env"] = _benchmark_process("benchmarks.env_throughput",
                                            ["--sizes", "32", "--steps", "5", "--min-seconds", "0.05"], None)
        results["train"] = train_throughput.main(["--tiny", "--algos", "sac", "eppo",
                                                  "--presets", "default", "--out", os.devnull])
        results["scale"] = _benchmark_process("benchmarks.scale", ["--tiny", "--algos", "seac", "--devices", "1", "2",
                                                                   "--processes", "--seeds", "0", "--chunks", "1"], None)
    else:
        results["env"] = _benchmark_process("benchmarks.env_throughput", ["--sizes", "1", "256", "1024", "4096", "16384", "65536"],
                                            os.path.join("results", "env_throughput.json"))
        results["train"] = train_throughput.main(["--out", os.path.join("results", "train_throughput.json")])
        results["scale"] = _benchmark_process("benchmarks.scale", [], os.path.join("results", "scale.json"))
    return results


def run_race(tiny: bool, budget_minutes: float) -> dict:
    """The race to 95% success (``benchmarks.race``): every algorithm, seed 0, against Brax's
    trainer from a cold start (also written to results/race.json); ``tiny``: PPO at the smoke
    size, to a level its runs can reach (so its stop is exercised)."""
    if tiny:
        return race.main(["--tiny", "--algos", "ppo", "--level", "0.05", "--budget-minutes", str(budget_minutes),
                          "--out", os.devnull])
    return race.main(["--budget-minutes", str(budget_minutes), "--out", os.path.join("results", "race.json")])


def collect(args: argparse.Namespace, say: Callable[[str], None]) -> dict:
    """Run everything and return the report's JSON (with ``args.resume``, skip finished stages;
    with ``args.rerun``, train those algorithms of ``args.finished`` again and keep the rest)."""
    seeds = list(range(args.seeds))
    budget_s = args.budget_minutes * 60
    few, many = _task_counts(args.tiny)
    settings = {"seeds": seeds, "budget_minutes": args.budget_minutes, "peer_budget_minutes": args.peer_budget_minutes,
                "tiny": args.tiny, "tasks100_seed": TASKS_100_SEED, "tasks1000_seed": TASKS_1000_SEED,
                "tasks_few": few, "tasks_many": many,
                "joules_per_flop": JOULES_PER_FLOP, "argv": args.argv}
    # What the results depend on; a rerun may train under another budget (its record names it).
    depends = ("seeds", "tiny", "tasks100_seed", "tasks1000_seed")
    same = (*depends, "budget_minutes", "peer_budget_minutes")
    finished = getattr(args, "finished", None)
    resume = getattr(args, "resume", False)
    if finished:
        PartialRun.check_same(finished["settings"], settings, depends, os.path.join(args.out, "report.json"))
    a_rerun = finished or (resume and "reruns" in (PartialRun.kept(args.out) or {}))
    run = PartialRun(args.out, settings, depends if a_rerun else same, resume, say)
    data: dict = {
        "settings": settings,
        "machine": machine_info(),
        "paper": PAPER,
        "algorithms": run.restored("algorithms", {}),
    }
    for stage in KEPT_STAGES:
        if run.restored(stage) is not None:
            data[stage] = run.restored(stage)
    if finished:
        data |= {key: finished[key] for key in ("settings", "claims", *KEPT_STAGES) if key in finished}
        data |= rerun_start(finished, "algorithms", args.rerun, args.argv, args.budget_minutes, "train_wall_s")
        # Brax's trainer beside a rerun algorithm takes that algorithm's preset: it runs again too.
        again = [name for name in data.get("peers", {}) if PEER_ALGOS[name] in args.rerun]
        data["peers"] = {name: r for name, r in data.get("peers", {}).items() if name not in again}
        data["reruns"][-1]["peers"] = again
        data["wall_s_before"] -= sum(finished["peers"][name]["wall_s"] for name in again)
        run.keep(data, "rerun started")  # so that a rerun killed in its first algorithm can --resume
    elif run.restored("reruns"):  # a killed rerun, resumed: the first command's settings and machine stay
        data |= {key: run.restored(key) for key in ("settings", "machine", "claims", "reruns", "wall_s_before")
                 if run.restored(key) is not None}
    if run.earlier is not None:
        data["settings"]["resumed_after"] = run.earlier["done"]

    for algo in ALGOS:
        if algo in data["algorithms"]:
            continue
        say(f"== training {LABELS[algo]} ({len(seeds)} seed(s) vmapped)")
        data["algorithms"][algo] = run_algorithm(algo, seeds, budget_s, args.out, args.tiny, say)
        data["algorithms"] = {a: data["algorithms"][a] for a in ALGOS if a in data["algorithms"]}
        run.keep(data, algo)
    if getattr(args, "race", None) and a_rerun:
        data["race"] = read_result(args.race)  # a rerun's new race replaces the kept one
    if set(data.get("peers", {})) != set(peers.run_names(args.tiny)):
        say("== Brax's trainers on the same env")
        data["peers"] = peers.brax_trainers(
            args.peer_budget_minutes * 60, progress=say,
            num_timesteps=4096 if args.tiny else None, tiny=args.tiny, kept=data.get("peers"),
        )
        run.keep(data, "peers")
    if "race" not in data:
        if getattr(args, "race", None):
            data["race"] = read_result(args.race)
        else:
            say("== the race to 95% success: one seed each, ours and Brax's trainer, nothing compiled")
            data["race"] = run_race(args.tiny, args.peer_budget_minutes)
        run.keep(data, "race")
    if "python_loop" not in data:
        say("== single-env Python loop")
        data["python_loop"] = peers.python_loop(seconds=0.5 if args.tiny else 10.0, small=args.tiny)
    if "throughput" not in data:
        say("== throughput benchmarks")
        data["throughput"] = run_throughput(args.tiny)
    data["total_wall_s"] = data.pop("wall_s_before", 0.0) + run.elapsed()
    run.finish()
    return data

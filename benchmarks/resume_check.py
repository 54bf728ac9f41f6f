"""Kill a training run with SIGKILL at random moments, resume it, and compare it bit for bit
with the same run never interrupted.

    python -m benchmarks.resume_check [--algo seac] [--total-steps N] [--kills 2] [--seed S]

Three processes of ``python -m seac_jax.train`` per kill plus one reference: the reference
runs to the end; the other is killed (``kill -9``) at a random moment after its newest
checkpoint, resumed with ``--resume``, killed again, ... and finally runs to the end. The
final checkpoints are compared leaf by leaf (every parameter, optimizer moment, replay slot,
env state and key), and so are the metrics and the final evaluation (timings excepted).
Writes ``results/resume_check.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

import jax
import numpy as np

from benchmarks.results_io import write_result
from seac_jax.resume import load_checkpoint
from seac_jax.run_dir import CHECKPOINT_DIR

TIMING = ("wall_time", "env_steps_per_s", "updates_per_s", "time_to_95", "time_to_99")


def _untimed(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in TIMING}


def _lines(run_dir: str) -> list[dict]:
    with open(os.path.join(run_dir, "metrics.jsonl")) as f:
        return [_untimed(json.loads(line)) for line in f]


def _leaf_bytes(x) -> bytes:
    if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
        x = jax.random.key_data(x)
    return np.asarray(x).tobytes()


def _dir_bytes(path: str) -> int:
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(path) for f in files)


def compare_runs(run_dir: str, reference: str) -> dict:
    """Leaf-by-leaf and line-by-line comparison of two finished run dirs."""
    _, state, _ = load_checkpoint(run_dir)
    _, expected, _ = load_checkpoint(reference)
    leaves, ref_leaves = jax.tree.leaves(state), jax.tree.leaves(expected)
    same_structure = jax.tree.structure(state) == jax.tree.structure(expected)
    differing = sum(
        a.dtype != b.dtype or _leaf_bytes(a) != _leaf_bytes(b) for a, b in zip(leaves, ref_leaves)
    )
    with open(os.path.join(run_dir, "final_eval.json")) as f:
        final = _untimed(json.load(f))
    with open(os.path.join(reference, "final_eval.json")) as f:
        final_ref = _untimed(json.load(f))
    return {
        "leaves": len(leaves),
        "bytes_compared": int(sum(len(_leaf_bytes(x)) for x in leaves)),
        "same_structure": bool(same_structure),
        "differing_leaves": int(differing),
        "metrics_lines": len(_lines(reference)),
        "metrics_identical": _lines(run_dir) == _lines(reference),
        "final_eval_identical": final == final_ref,
    }


def _finished_steps(checkpoints: str) -> list[int]:
    """Steps whose save completed (orbax renames a step's temporary dir to its number)."""
    if not os.path.isdir(checkpoints):
        return []
    return sorted(int(name) for name in os.listdir(checkpoints) if name.isdigit())


def _train(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "seac_jax.train", *args, "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def main(argv: list[str] | None = None) -> int:
    """Run the check; exit status 0 only when the resumed run is identical."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.resume_check", description=__doc__.split("\n\n")[0])
    parser.add_argument("--algo", default="seac")
    parser.add_argument("--total-steps", type=int, default=2_097_152)
    parser.add_argument("--checkpoint-every", type=int, default=524_288)
    parser.add_argument("--kills", type=int, default=2, help="SIGKILLs before the run may finish")
    parser.add_argument("--seed", type=int, default=0, help="seed of the run and of the kill times")
    parser.add_argument("--extra", nargs=argparse.REMAINDER, default=[], help="more train flags")
    parser.add_argument("--out", default=os.path.join("results", "resume_check.json"))
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    common = ["--algo", args.algo, "--total-steps", str(args.total_steps), "--seed", str(args.seed),
              "--checkpoint-every", str(args.checkpoint_every), *args.extra]
    with tempfile.TemporaryDirectory() as tmp:
        reference, killed = os.path.join(tmp, "reference"), os.path.join(tmp, "killed")
        t0 = time.perf_counter()
        proc = _train([*common, "--run-dir", reference])
        _, err = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"reference run failed:\n{err}")
        reference_s = time.perf_counter() - t0
        print(f"reference run: {reference_s:.1f} s", flush=True)

        kills = []
        resume = []
        for i in range(args.kills):
            proc = _train([*common, "--run-dir", killed, *resume])
            checkpoints = os.path.join(killed, CHECKPOINT_DIR)
            seen = _finished_steps(checkpoints)
            # Wait for one checkpoint newer than those already there, then a random time more.
            while proc.poll() is None:
                steps = _finished_steps(checkpoints)
                if steps and (not seen or steps[-1] > seen[-1]):
                    break
                time.sleep(0.2)
            time.sleep(rng.uniform(0.0, 10.0))
            if proc.poll() is not None:
                print(f"kill {i + 1}: the run had already finished", flush=True)
                break
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            steps = _finished_steps(checkpoints)
            kills.append({"newest_checkpoint": steps[-1], "checkpoints": steps})
            print(f"kill {i + 1}: SIGKILL; newest good checkpoint at env step {steps[-1]}", flush=True)
            resume = ["--resume"]
        proc = _train(["--run-dir", killed, "--resume"])
        _, err = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"resumed run failed:\n{err}")
        comparison = compare_runs(killed, reference)
        checkpoint_dir = os.path.join(reference, CHECKPOINT_DIR)
        steps = _finished_steps(checkpoint_dir)
        comparison.update(
            checkpoint_bytes=_dir_bytes(os.path.join(checkpoint_dir, str(steps[-1]))),
            reference_wall_s=reference_s,
        )
    identical = (
        comparison["same_structure"] and comparison["differing_leaves"] == 0
        and comparison["metrics_identical"] and comparison["final_eval_identical"]
    )
    result = {"settings": vars(args), "kills": kills, "identical": bool(identical), **comparison}
    write_result(args.out, result)
    print(json.dumps(result, indent=2))
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())

"""Seconds to compile each program of each algorithm, and its HLO size, cold and warm.

Usage: ``python -m benchmarks.compile_time [--algos seac sac ppo eppo] [--out results/compile_time.json]``.

Each algorithm is measured in a fresh subprocess (so nothing is cached in memory) twice:
``cold`` with an empty persistent compilation cache and ``warm`` with the cache the cold
run filled. A program's time is ``lower`` (tracing to StableHLO) plus ``compile`` (XLA);
``hlo_kb`` is the size of the optimised HLO text. The programs are those ``loop.train``
runs: init, warm-up, a training chunk and the evaluation (periodic and final alike).
``first_eval_s`` is what a user waits: ``loop.train`` from its call until its first
evaluation is known (every program compiled, one chunk trained, one evaluation run), in a
fresh interpreter with its own cache, cold then warm. (A metrics line's ``wall_time`` is
taken before its evaluation runs, so the first line's excludes the evaluation's compilation.)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time

from benchmarks.fresh_process import call_in_fresh_process
from benchmarks.results_io import write_result

ALGOS = ("seac", "sac", "ppo", "eppo")
# The programs loop.train compiles (the final evaluation runs the periodic one in batches).
PROGRAMS = ("init", "warmup", "chunk", "evaluate")


def measure_in_process(algo: str, cache_dir: str) -> dict:
    """Lower and compile every program of ``algo``'s default config here; seconds and sizes."""
    import jax
    import numpy as np

    from seac_jax.compilation_cache import enable
    from seac_jax.configs import default_preset
    from seac_jax.programs import programs_for, run_keys

    enable(cache_dir)
    t_start = time.perf_counter()
    config = default_preset(algo)
    programs = programs_for(config)
    hp = config.hyperparams()
    train_key, eval_key = run_keys(config.seed)
    started = jax.eval_shape(programs.init, train_key, hp)
    state = jax.eval_shape(programs.warmup, started, hp)
    calls = {
        "init": (programs.init, (train_key, hp)),
        "warmup": (programs.warmup, (started, hp)),
        "chunk": (programs.chunk, (state, hp, np.int32(1))),
        "evaluate": (programs.evaluate, (state, eval_key, hp)),
    }
    out = {}
    for name, (fn, args) in calls.items():
        t0 = time.perf_counter()
        lowered = fn.lower(*args)
        t1 = time.perf_counter()
        compiled = lowered.compile()
        t2 = time.perf_counter()
        out[name] = dict(lower_s=t1 - t0, compile_s=t2 - t1, total_s=t2 - t0, hlo_kb=len(compiled.as_text()) / 1024)
    out["all_s"] = time.perf_counter() - t_start
    return out


def first_evaluation_in_process(algo: str, cache_dir: str) -> dict:
    """Seconds from calling ``loop.train`` on ``algo``'s default config until it returns
    its first evaluation (through the cache at ``cache_dir``)."""
    from seac_jax.compilation_cache import enable
    from seac_jax.configs import default_preset
    from seac_jax.loop import train

    enable(cache_dir)
    t0 = time.perf_counter()
    _, history = train(default_preset(algo), checkpoint_every=None, budget_s=0.0)
    return {"first_eval_s": time.perf_counter() - t0, "success_rate": history[0]["eval"]["success_rate"],
            "env_steps": history[0]["env_steps"]}


def main(argv=None) -> dict:
    """Measure every requested algorithm cold and warm; write the JSON result."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument("--out", default="results/compile_time.json")
    args = parser.parse_args(argv)
    result = {}
    for algo in args.algos:
        with tempfile.TemporaryDirectory() as cache_dir:
            cold = call_in_fresh_process("benchmarks.compile_time", "measure_in_process", algo, cache_dir)
            warm = call_in_fresh_process("benchmarks.compile_time", "measure_in_process", algo, cache_dir)
        with tempfile.TemporaryDirectory() as cache_dir:
            cold |= call_in_fresh_process("benchmarks.compile_time", "first_evaluation_in_process", algo, cache_dir)
            warm |= call_in_fresh_process("benchmarks.compile_time", "first_evaluation_in_process", algo, cache_dir)
        result[algo] = {"cold": cold, "warm": warm}
        print(algo, f"programs one after another: cold {cold['all_s']:.1f} s, warm {warm['all_s']:.1f} s; "
              f"train() to its first evaluation: cold {cold['first_eval_s']:.1f} s, warm {warm['first_eval_s']:.1f} s",
              file=sys.stderr)
        for name in PROGRAMS:
            print(f"  {name:15s} cold {cold[name]['total_s']:6.2f} s  warm {warm[name]['total_s']:6.2f} s  "
                  f"HLO {cold[name]['hlo_kb']:7.1f} KB", file=sys.stderr)
    return write_result(args.out, {"algorithms": result})


if __name__ == "__main__":
    main()

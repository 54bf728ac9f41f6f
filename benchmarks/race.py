"""Time to a success level, ours against Brax's trainer on the same env, one seed each on equal terms.

    python -m benchmarks.race [--algos seac sac eppo ppo] [--seeds 0] [--level 0.95]
                              [--budget-minutes 5] [--out results/race.json] [--tiny] [--keep]

The report's side-by-side run is not a race: ours trains all its seeds vmapped in one program
(twice the work per second with two seeds) and evaluates PPO every 2 M env steps, Brax's
trainer one seed every ~229 k. Here each trainer runs one seed in a fresh interpreter with
nothing compiled (Brax's and ours alike; ours with an empty persistent compilation cache,
then once more with the cache that run filled, as a user's second run finds it), evaluates
1 000 fresh tasks at the same env steps (ours with ``eval_every`` set to the spacing of
Brax's evaluations, taken from its run), and stops at its first evaluation at or above the
level, or at its first one after the budget. A time is seconds from the trainer's call to
the moment that evaluation's result is known: compilation and every earlier evaluation
included, interpreter start and imports not.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time

import numpy as np

from benchmarks import peers
from benchmarks.fresh_process import call_in_fresh_process
from benchmarks.results_io import code_version, write_result
from seac_jax.learning_curve import first_reaching

ALGOS = ("seac", "sac", "eppo", "ppo")
# Brax's (trainer, elastic) for each algorithm of ours.
VARIANT = {peers.our_algo(*variant): variant for variant in peers.VARIANTS}
LEGS = ("brax", "ours_cold", "ours_warm")


def ours_in_process(algo: str, seed: int, level: float, budget_s: float, eval_every: int | None,
                    cache_dir: str, tiny: bool) -> dict:
    """Our trainer on ``algo``'s default preset (``tiny``: a smoke test's) until ``level``; its curve."""
    from benchmarks.smoke import tiny_training
    from seac_jax.compilation_cache import enable
    from seac_jax.configs import default_preset
    from seac_jax.loop import train

    used = enable(cache_dir)
    if used != cache_dir:  # JAX had a cache directory already: this run would not start cold
        raise RuntimeError(f"the compilation cache is {used!r}, not the race's own {cache_dir!r}")
    overrides = tiny_training(algo) if tiny else {}
    if eval_every is not None and not tiny:
        overrides["eval_every"] = eval_every
    config = default_preset(algo, seed=seed, **overrides)
    curve: list[dict] = []
    start = time.perf_counter()

    def log(line: dict) -> None:
        ev = line["eval"]
        curve.append({"env_steps": line["env_steps"], "wall_time": time.perf_counter() - start,
                      **{k: ev[k] for k in ("success_rate", "mean_return", "mean_control_steps", "mean_task_time")}})
        print(f"ours {algo}: {line['env_steps']:>10,} steps  {curve[-1]['wall_time']:6.1f} s  "
              f"success {ev['success_rate']:.3f}", file=sys.stderr, flush=True)

    train(config, log=log, until_success=level, budget_s=budget_s, checkpoint_every=None, compilation_cache=False)
    return {"curve": curve, "wall_s": time.perf_counter() - start, "eval_every": config.eval_every}


def brax_in_process(algo: str, seed: int, level: float, budget_s: float, tiny: bool) -> dict:
    """Brax's trainer set beside ``algo`` (``peers.brax_run``) until ``level``; its run."""
    import jax

    if jax.config.jax_compilation_cache_dir:  # Brax's trainer would load programs instead of compiling them
        raise RuntimeError(f"JAX's compilation cache is on ({jax.config.jax_compilation_cache_dir!r}); "
                           "Brax's run would not start cold")
    kind, elastic = VARIANT[algo]
    return peers.brax_run(kind, elastic, budget_s, num_timesteps=4096 if tiny else None, small=tiny, seed=seed,
                          until_success=level, progress=lambda text: print(text, file=sys.stderr, flush=True))


def _trained(curve: list[dict]) -> list[dict]:
    """A curve's evaluations after some training (Brax's trainer also evaluates before any; ours never)."""
    return [p for p in curve if p["env_steps"] > 0]


def eval_spacing(curve: list[dict]) -> int | None:
    """The env steps between a run's evaluations after its first training one (median)."""
    steps = [p["env_steps"] for p in _trained(curve)]
    return int(np.median(np.diff(steps))) if len(steps) > 1 else None


def outcome(curve: list[dict], level: float) -> dict:
    """When a curve first reached ``level``: wall seconds and env steps (None if never), when its
    first evaluation after some training came, and its evaluations."""
    trained = _trained(curve)
    return {"time_to_level": first_reaching(trained, level), "steps_to_level": first_reaching(trained, level, at="env_steps"),
            "first_eval_s": trained[0]["wall_time"] if trained else None, "evaluations": len(curve),
            "last_success": curve[-1]["success_rate"] if curve else None}


def race(algo: str, seed: int, level: float, budget_s: float, tiny: bool) -> dict:
    """Brax's run, then ours cold and warm at Brax's evaluation spacing, each in a fresh process."""
    print(f"== {algo}, seed {seed}: Brax's trainer", file=sys.stderr, flush=True)
    # No cache directory for JAX from our environment: each child decides its own.
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    runs = {"brax": call_in_fresh_process("benchmarks.race", "brax_in_process", algo, seed, level, budget_s, tiny,
                                          env=env)}
    spacing = eval_spacing(runs["brax"]["curve"])
    if spacing is None and not tiny:
        raise RuntimeError(f"Brax's {algo} run evaluated fewer than twice after training began: no spacing to race at")
    with tempfile.TemporaryDirectory() as cache_dir:
        for leg in ("ours_cold", "ours_warm"):
            print(f"== {algo}, seed {seed}: ours, {leg[5:]} compilation cache", file=sys.stderr, flush=True)
            runs[leg] = call_in_fresh_process("benchmarks.race", "ours_in_process", algo, seed, level, budget_s,
                                              spacing, cache_dir, tiny, env=env)
    return {"algo": algo, "seed": seed, "brax_name": peers.run_name(*VARIANT[algo]), "eval_every": spacing,
            **{leg: outcome(runs[leg]["curve"], level) for leg in LEGS},
            "curves": {leg: runs[leg]["curve"] for leg in LEGS}}


def main(argv=None) -> dict:
    """Race every requested algorithm and seed; write the JSON result."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.race", description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0], help="seeds, each raced alone (default 0)")
    parser.add_argument("--level", type=float, default=0.95, help="the success rate to reach, in (0, 1] (default 0.95)")
    parser.add_argument("--budget-minutes", type=float, default=5.0,
                        help="each run stops at its first evaluation after this many minutes (default 5)")
    parser.add_argument("--tiny", action="store_true", help="the smoke-test size of ours and Brax's (a test of the race)")
    parser.add_argument("--out", default="results/race.json")
    parser.add_argument("--keep", action="store_true",
                        help="keep the rows of --out's race (same level, budget and size) for the algorithms and "
                        "seeds not raced now, e.g. after one preset changed; every row names its commit")
    args = parser.parse_args(argv)
    if not 0.0 < args.level <= 1.0:
        parser.error(f"--level={args.level} must be a success rate in (0, 1]")
    if not 0 < args.budget_minutes < math.inf:
        parser.error(f"--budget-minutes={args.budget_minutes} must be > 0 and finite")
    settings = {"level": args.level, "budget_s": args.budget_minutes * 60, "tiny": args.tiny}
    raced = {(algo, seed) for algo in args.algos for seed in args.seeds}
    kept = _kept_rows(parser, args.out, settings, raced) if args.keep else []  # checked before hours of racing
    code = code_version()  # the code the race starts with (files may change while it runs)
    rows = [race(algo, seed, args.level, args.budget_minutes * 60, args.tiny) | {"code": code}
            for algo in args.algos for seed in args.seeds]
    for r in rows:
        times = "  ".join(f"{leg} {_seconds(r[leg]['time_to_level'])}" for leg in LEGS)
        print(f"{r['algo']:5s} seed {r['seed']}: to {args.level:.0%}: {times}", file=sys.stderr)
    rows = sorted(kept + rows, key=lambda r: (ALGOS.index(r["algo"]), r["seed"]))
    return write_result(args.out, {"benchmark": "race", **settings, "rows": rows}, code)


def _kept_rows(parser: argparse.ArgumentParser, path: str, settings: dict, raced: set) -> list[dict]:
    """The rows of the race in ``path`` that this one does not run again, each with the commit
    it was raced at; refuses a missing file or one raced under other settings."""
    if not os.path.isfile(path):
        parser.error(f"--keep needs --out naming an earlier race's result; {path!r} is not a file")
    with open(path) as f:
        earlier = json.load(f)
    changed = [f"{k}: {earlier.get(k)!r} (in {path}) -> {v!r}" for k, v in settings.items() if earlier.get(k) != v]
    if changed:
        parser.error(f"--keep: the race in {path} ran under other settings ({'; '.join(changed)}); use its flags")
    return [r if "code" in r else r | {"code": earlier.get("code")}
            for r in earlier["rows"] if (r["algo"], r["seed"]) not in raced]


def _seconds(value: float | None) -> str:
    return "not reached" if value is None else f"{value:.1f} s"


if __name__ == "__main__":
    main()

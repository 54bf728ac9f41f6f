"""The paper's claims tested with several seeds, and where they break.

    python -m benchmarks.claims --out reports/NAME [--seeds 5] [--budget-minutes 15]
    python -m benchmarks.claims --from-json reports/NAME/claims.json
    python -m benchmarks.claims --from-json reports/NAME/partial.json   # a run still going: what it has
    python -m benchmarks.claims --out reports/NAME --rerun default/ppo  # train one run again, keep the rest

Trains SEAC, SAC (5 Hz), PPO (5 Hz) and SEAC with MOSEAC's adaptive reward on the default
physics, ``--seeds`` seeds each vmapped in one program; a sweep of SEAC's reward weights
(the trade-off between control steps and task time); then SEAC, SEAC+MOSEAC and SAC under
each breaking condition (friction 0.6, the goal counted on the path, the paper's preset,
randomised physics, a mass change), ``--condition-seeds`` seeds each. Every seed is
evaluated on 1000 fresh tasks; each claim gets a mean, a 95% interval over seeds and a
verdict (``benchmarks.claims.verdicts``). Writes ``claims.md``, ``claims.json`` and the
trade-off figure; a killed run goes on with ``--resume``. ``--rerun`` trains named runs of a
finished claims run again (their preset or code changed) and keeps the others; each run
records the commit it was trained at.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from benchmarks.claims import markdown
from benchmarks.claims.runs import (CONDITIONS, EVAL_TASKS, VARIANTS, config_for, run_label, run_name, setting_rows,
                                   train_and_measure)
from benchmarks.claims.verdicts import judge
from benchmarks.partial_run import PartialRun
from benchmarks.rerun import finished_for_rerun, refuse_resuming_finished, rerun_start
from benchmarks.results_io import machine_info
from benchmarks.smoke import tiny_training

__all__ = ["main"]

MAIN_VARIANTS = ("seac", "sac", "ppo", "seac+moseac")
BREAKING = tuple(c for c in CONDITIONS if c != "default")
"""The conditions where the claims may break (all but the default physics)."""
CONDITION_VARIANTS = ("seac", "seac+moseac", "sac")
DEFAULT_SWEEP = ("alpha_time=4,8,16", "alpha_energy=0.5,1")
FIRST_COMMANDS = ("argv", "budget_minutes")
"""Settings a rerun keeps from the command that made the finished run (the page names that one)."""
TINY_TASKS = 32
"""Tasks a --tiny run evaluates each seed on (its evaluation program plays 16 at a time)."""


def _parse(argv) -> argparse.Namespace:
    from seac_jax.members import Members, parse_sweep

    parser = argparse.ArgumentParser(prog="python -m benchmarks.claims", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=None, help="output directory (default reports/<date>-claims)")
    parser.add_argument("--seeds", type=int, default=5, help="seeds per algorithm on the default physics (default 5)")
    parser.add_argument("--condition-seeds", type=int, default=3, help="seeds per run of a breaking condition (default 3)")
    parser.add_argument("--sweep-seeds", type=int, default=3, help="seeds per setting of the reward-weight sweep (default 3)")
    parser.add_argument("--sweep", action="append", default=None, metavar="FIELD=V1,V2",
                        help=f"SEAC's reward-weight sweep (repeatable; default {' '.join(DEFAULT_SWEEP)}, "
                        "or with --resume or --rerun the run's own)")
    parser.add_argument("--conditions", nargs="*", default=None,
                        help=f"breaking conditions to run (default all: {', '.join(BREAKING)}; with --resume or "
                        "--rerun the run's own)")
    parser.add_argument("--budget-minutes", type=float, default=60.0,
                        help="wall-clock cap per run (all its seeds); a run that reaches it stops at its next "
                        "evaluation and the runs table says so (default 60: on 2 CPU cores SEAC's default preset "
                        "with 5 seeds takes ~20, PPO's ~36 alone, more beside other work; the paper preset is the "
                        "run it is for)")
    parser.add_argument("--tiny", action="store_true", help="a few thousand steps per run, two seeds (smoke test)")
    parser.add_argument("--from-json", default=None, help="redraw claims.md from its claims.json, no training")
    parser.add_argument("--resume", action="store_true",
                        help="go on from the runs a killed run left in --out/partial.json (same flags)")
    parser.add_argument("--rerun", nargs="+", default=None, metavar="RUN",
                        help="train these runs of --out/claims.json again (e.g. default/ppo after its preset "
                        "changed) and keep every other run; a killed rerun goes on with --resume alone")
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    for name in ("seeds", "condition_seeds", "sweep_seeds"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')}={getattr(args, name)} must be >= 1")
    if not args.budget_minutes > 0:
        parser.error(f"--budget-minutes={args.budget_minutes} must be > 0")
    unknown = [c for c in args.conditions or [] if c not in BREAKING]
    if unknown:
        parser.error(f"--conditions {unknown} unknown; allowed: {list(BREAKING)}")
    args.finished = finished_for_rerun(parser, args, "claims.json", lambda run: run["runs"])
    refuse_resuming_finished(parser, args, "claims.json", "RUN")
    resuming = args.resume and args.out and not args.from_json
    left = PartialRun.kept_settings(args.out) if resuming else None  # what a killed run left
    # A resumed run or a rerun keeps the sweep and conditions it started with.
    kept = args.finished["settings"] if args.finished else left
    if kept and args.sweep is None:
        args.sweep = [f"{k}={','.join(map(str, vs))}" for k, vs in kept["sweep"].items()]
    if args.conditions is None:
        args.conditions = list((kept or {}).get("conditions") or BREAKING)
    try:
        args.sweep = parse_sweep(args.sweep or list(DEFAULT_SWEEP))
        Members.of(config_for("default", "seac"), [0], args.sweep)  # a bad field fails now, not after hours
    except ValueError as err:
        parser.error(str(err))
    return args


def plan(settings: dict) -> list[tuple[str, str, int, dict | None]]:
    """Every run a claims run trains, in order: (condition, variant, seeds, sweep or None)."""
    runs = [("default", v, settings["seeds"], None) for v in MAIN_VARIANTS]
    runs.append(("default", "seac", settings["sweep_seeds"], settings["sweep"]))
    return runs + [(c, v, settings["condition_seeds"], None) for c in settings["conditions"] for v in CONDITION_VARIANTS]


def judged_so_far(partial: dict) -> dict:
    """A partial.json's runs judged as far as they go: the default physics once its five runs
    are done, each condition whose three runs are; ``pending`` names the runs still to train."""
    pending = [(c, run_label(c, v, sweep)) for c, v, _, sweep in plan(partial["settings"])
               if run_label(c, v, sweep) not in partial["runs"]]
    unfinished = {c for c, _ in pending}
    if "default" in unfinished:
        raise SystemExit(f"error: nothing to judge yet: the default physics' runs are not all done "
                         f"(pending: {', '.join(name for c, name in pending if c == 'default')})")
    done = [c for c in partial["settings"]["conditions"] if c not in unfinished]
    return {**partial, "claims": judge_all(partial["runs"], done),
            "total_wall_s": partial.get("wall_s_before", 0.0) + partial["elapsed_s"],
            "pending": [name for _, name in pending]}


def collect(args: argparse.Namespace, say) -> dict:
    """Train every run (skipping those a resumed run finished) and judge the claims."""
    def overrides(variant: str) -> dict:
        return tiny_training(VARIANTS[variant][0]) if args.tiny else {}

    settings = {"seeds": args.seeds, "condition_seeds": args.condition_seeds, "sweep_seeds": args.sweep_seeds,
                "sweep": {k: list(v) for k, v in args.sweep.items()}, "conditions": list(args.conditions),
                "budget_minutes": args.budget_minutes, "tiny": args.tiny, "argv": args.argv}
    # What the runs' results depend on; not the budget, which is a machine's wall-clock cap: each
    # run records the one it trained under and whether it stopped at it.
    same = ("seeds", "condition_seeds", "sweep_seeds", "sweep", "tiny")
    if args.finished:  # a rerun: the finished run's settings must be these, and its command stays its own
        PartialRun.check_same(args.finished["settings"], settings, (*same, "conditions"),
                              os.path.join(args.out, "claims.json"))
        settings |= {k: args.finished["settings"][k] for k in FIRST_COMMANDS}
    partial = PartialRun(args.out, settings, same, args.resume, say)
    data = {"settings": settings, "machine": machine_info(),
            "runs": partial.restored("runs", {}), "reruns": partial.restored("reruns", []),
            "wall_s_before": partial.restored("wall_s_before", 0.0)}
    if args.finished:
        data |= rerun_start(args.finished, "runs", args.rerun, args.argv, args.budget_minutes, "wall_s")
        partial.keep(data, "rerun started")  # so that a rerun killed in its first run can --resume
    elif data["reruns"]:  # a killed rerun, resumed: the page still names the command and machine that began it all
        settings |= {k: partial.restored("settings")[k] for k in FIRST_COMMANDS}
        data["machine"] = partial.restored("machine")
    runs = plan(settings | {"sweep": args.sweep})
    for condition, variant, seeds, sweep in runs:
        name = run_label(condition, variant, sweep)
        if name in data["runs"]:
            continue
        say(f"== {name} ({seeds} seed(s){' x ' + str(sweep) if sweep else ''}, vmapped)")
        cap = CONDITIONS[condition].budget_minutes
        budget_s = 60 * min(args.budget_minutes, cap if cap is not None else args.budget_minutes)
        data["runs"][name] = train_and_measure(condition, variant, range(seeds), budget_s, args.out, say,
                                               sweep=sweep, episodes=TINY_TASKS if args.tiny else EVAL_TASKS,
                                               **overrides(variant))
        partial.keep(data, name)
    order = {run_label(c, v, sweep): i for i, (c, v, _, sweep) in enumerate(runs)}
    data["runs"] = dict(sorted(data["runs"].items(), key=lambda kv: order.get(kv[0], len(order))))
    data["claims"] = judge_all(data["runs"], args.conditions)
    data["total_wall_s"] = data.pop("wall_s_before") + partial.elapsed()
    partial.finish()
    return data


def judge_all(runs: dict, conditions) -> dict:
    """The claims on the default physics (with every change of SEAC as a candidate), and per condition."""
    rows = {name: r["rows"] for name, r in runs.items()}
    candidates = {"SEAC": rows["default/seac"], "SEAC+MOSEAC": rows["default/seac+moseac"]}
    candidates |= {f"SEAC {k}": v for k, v in setting_rows(runs["default/seac sweep"]).items()}
    out = {"default": judge(candidates, rows["default/sac"], {"SAC": rows["default/sac"], "PPO": rows["default/ppo"]})}
    for c in conditions:
        sac = rows[run_name(c, "sac")]
        out[c] = judge({"SEAC": rows[run_name(c, "seac")], "SEAC+MOSEAC": rows[run_name(c, "seac+moseac")]},
                       sac, {"SAC": sac})
    return out


def main(argv=None) -> int:
    """CLI entry point: ``python -m benchmarks.claims`` (train and judge, or redraw with --from-json)."""
    args = _parse(argv)
    if args.from_json:
        with open(args.from_json) as f:
            data = json.load(f)
        if "claims" not in data:  # a partial.json: a run that was killed or is still going
            data = judged_so_far(data)
        out = args.out or os.path.dirname(os.path.abspath(args.from_json))
        markdown.render(data, out)
        print(f"redrew {out}/claims.md from {args.from_json}")
        return 0
    args.out = args.out or os.path.join("reports", time.strftime("%Y-%m-%d") + "-claims")
    os.makedirs(args.out, exist_ok=True)
    start = time.perf_counter()

    def say(text: str) -> None:
        print(f"[{time.perf_counter() - start:7.0f} s] {text}", flush=True)

    data = collect(args, say)
    markdown.render(data, args.out)
    say(f"wrote {args.out}/claims.md, claims.json and the trade-off figure")
    return 0

"""The paper's experiment on our env, side by side with peers, as a report with figures.

    python -m benchmarks.report --out reports/NAME [--seeds N] [--budget-minutes M]
    python -m benchmarks.report --from-json reports/NAME/report.json [--out DIR] [--race RACE_JSON]
    python -m benchmarks.report --out reports/NAME --rerun ppo eppo [--race RACE_JSON]  # train these again, keep the rest

Trains SEAC, SAC (5 Hz), PPO (5 Hz) and elastic PPO on their default presets with N seeds
each (the seeds of one algorithm vmapped in one program), evaluates every seed on the same
100 tasks (one task seed for all algorithms, as the paper does) and on 1000 more, runs Brax's
own SAC and PPO trainers on the same env (5 Hz and elastic), the race to 95% success against
them (``benchmarks.race``: one seed each, nothing compiled), a single-env Python loop, and
the env and training throughput benchmarks, and writes ``report.md``, five PNG figures and
``report.json`` (every number; ``--from-json`` redraws figures and tables from it without
training). ``--rerun`` trains named algorithms of a finished report again (their preset or
code changed), with the Brax trainer beside each (it takes their preset), and keeps the rest;
the report names each rerun's command and commit.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from benchmarks.report import collect, markdown
from benchmarks.report.labels import ALGOS
from benchmarks.rerun import finished_for_rerun, refuse_resuming_finished
from benchmarks.results_io import read_result

__all__ = ["main"]


def _add_claims(data: dict, path: str | None) -> None:
    """Put a claims run's settings and verdicts into the report's data (kept in report.json)."""
    if path is None:
        return
    claims = read_result(path)
    data["claims"] = {key: claims[key] for key in ("source", "settings", "claims", "reruns") if key in claims}


def main(argv=None) -> int:
    """CLI entry point: ``python -m benchmarks.report`` (train and report, or redraw with --from-json)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.report", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=None, help="report directory (default reports/<date>, or beside --from-json)")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per algorithm, vmapped (default 2)")
    parser.add_argument("--budget-minutes", type=float, default=15.0,
                        help="wall-clock cap per algorithm's training (all seeds); a run that reaches it stops at "
                        "its next evaluation (default 15: the default presets of 2 seeds finish inside it)")
    parser.add_argument("--peer-budget-minutes", type=float, default=4.0,
                        help="wall-clock cap per Brax trainer run (default 4)")
    parser.add_argument("--tiny", action="store_true",
                        help="a few thousand steps per algorithm, Brax's two trainers on one env each, the env "
                        "benchmark at 32 envs (smoke test)")
    parser.add_argument("--from-json", default=None, help="redraw a report from its report.json, no training")
    parser.add_argument("--claims", default=None, metavar="CLAIMS_JSON",
                        help="add the verdicts of a `python -m benchmarks.claims` run (its claims.json) as a section")
    parser.add_argument("--race", default=None, metavar="RACE_JSON",
                        help="take the race to 95%% from a `python -m benchmarks.race` run (its JSON) instead of "
                        "running it; with --from-json, add or replace the report's race")
    parser.add_argument("--resume", action="store_true",
                        help="go on from the stages a killed run left in --out/partial.json (same flags)")
    parser.add_argument("--rerun", nargs="+", default=None, choices=ALGOS, metavar="ALGO",
                        help=f"train these algorithms of --out/report.json again (one of {', '.join(ALGOS)}; e.g. "
                        "ppo after its preset changed), with Brax's trainer beside each (it takes their preset), "
                        "and keep everything else, the race too unless --race gives a new one; a killed rerun goes "
                        "on with --resume alone")
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    args.finished = finished_for_rerun(parser, args, "report.json", lambda run: run["algorithms"])
    refuse_resuming_finished(parser, args, "report.json", "ALGO")
    if args.claims is not None and not os.path.isfile(args.claims):
        # Checked now, not after the training: a bad path would lose the whole report.
        parser.error(f"--claims {args.claims!r} is not a file (give the claims.json of a benchmarks.claims run)")
    if args.race is not None and not os.path.isfile(args.race):
        parser.error(f"--race {args.race!r} is not a file (give the JSON a benchmarks.race run wrote)")
    if args.seeds < 1:
        parser.error(f"--seeds={args.seeds} must be >= 1")
    if not (args.budget_minutes > 0 and args.peer_budget_minutes > 0):
        parser.error("--budget-minutes and --peer-budget-minutes must be > 0")
    if args.from_json:
        with open(args.from_json) as f:
            data = json.load(f)
        out = args.out or os.path.dirname(os.path.abspath(args.from_json))
        _add_claims(data, args.claims)
        if args.race is not None:
            data["race"] = read_result(args.race)
        markdown.render(data, out)
        print(f"redrew {out}/report.md from {args.from_json}")
        return 0
    args.out = args.out or os.path.join("reports", time.strftime("%Y-%m-%d"))
    os.makedirs(args.out, exist_ok=True)
    start = time.perf_counter()

    def say(text: str) -> None:
        print(f"[{time.perf_counter() - start:7.0f} s] {text}", flush=True)

    data = collect.collect(args, say)
    _add_claims(data, args.claims)
    markdown.render(data, args.out)
    say(f"wrote {args.out}/report.md, report.json and figures")
    return 0

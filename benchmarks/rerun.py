"""Training named parts of a finished benchmark run again (``--rerun``: their preset or code
changed) while keeping the rest, for ``benchmarks.claims`` (its runs) and ``benchmarks.report``
(its algorithms); each rerun is recorded with the command, date, commit and machine that made it."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import time
from collections.abc import Callable

from benchmarks.partial_run import PartialRun
from benchmarks.results_io import code_version, commit_label, machine_info


def finished_for_rerun(parser: argparse.ArgumentParser, args: argparse.Namespace, filename: str,
                       runs_of: Callable[[dict], dict]) -> dict | None:
    """The finished run in ``args.out/filename`` whose parts ``args.rerun`` names (``runs_of``
    gives them by name; None without ``--rerun``); refuses, naming what is allowed, what cannot
    be rerun. A part named twice is trained once."""
    if not args.rerun:
        return None
    args.rerun = list(dict.fromkeys(args.rerun))
    kind = os.path.splitext(filename)[0]
    if args.resume or args.from_json:
        parser.error(f"--rerun starts from --out's finished {filename}; it takes neither --resume (a killed "
                     "rerun goes on with --resume alone) nor --from-json")
    if not args.out:
        parser.error(f"--rerun needs --out naming the folder of a finished {kind} run")
    path = os.path.join(args.out, filename)
    if not os.path.isfile(path):
        parser.error(f"--rerun needs --out naming a finished {kind} run; {path!r} is not a file")
    with open(path) as f:
        finished = json.load(f)
    unknown = [name for name in args.rerun if name not in runs_of(finished)]
    if unknown:
        parser.error(f"--rerun {unknown} not in {path}; its runs: {list(runs_of(finished))}")
    return finished


def refuse_resuming_finished(parser: argparse.ArgumentParser, args: argparse.Namespace, filename: str,
                             what: str) -> None:
    """Refuse ``--resume`` where ``args.out`` holds a finished ``filename`` and no partial run:
    there is nothing to resume, and training it all again would overwrite it."""
    if (args.resume and args.out and not args.from_json and not PartialRun.exists(args.out)
            and os.path.isfile(os.path.join(args.out, filename))):
        parser.error(f"--resume: {args.out!r} holds a finished {filename} and no partial.json: nothing to resume "
                     f"(training it all again would overwrite it; --rerun {what} trains {what.lower()}s of it again)")


def rerun_record(names, argv, budget_minutes: float) -> dict:
    """The entry a rerun adds to its run's ``reruns``: what it trained, by which command, when,
    at which commit, on which machine, under which budget."""
    return {"runs": list(names), "argv": list(argv), "date": time.strftime("%Y-%m-%d"), "code": code_version(),
            "machine": machine_info(), "budget_minutes": budget_minutes}


def rerun_start(finished: dict, parts: str, names, argv, budget_minutes: float, wall_s: str) -> dict:
    """What a rerun's data starts from: the finished run's ``parts`` but the ``names`` it trains
    again, its machine, its reruns with this one added, and its time less the replaced parts'
    (each part's ``wall_s``)."""
    replaced_s = sum(finished[parts][name][wall_s] for name in names)
    return {parts: {k: v for k, v in finished[parts].items() if k not in names}, "machine": finished["machine"],
            "reruns": finished.get("reruns", []) + [rerun_record(names, argv, budget_minutes)],
            "wall_s_before": finished["total_wall_s"] - replaced_s}


def reruns_paragraph(reruns: list[dict], program: str, budget_unit: str,
                     label: Callable[[str], str] = str) -> str:
    """A paragraph naming the parts trained again after the first command (empty if none)."""
    lines = []
    for r in reruns:
        commit = commit_label(r["code"]) or "outside git"
        lines.append(f"Then `python -m {program} {shlex.join(r['argv'])}` trained {', '.join(map(label, r['runs']))} "
                     f"again ({r['date']}, commit {commit}, {r['machine']['cpu_count']} CPU cores, budget "
                     f"{r['budget_minutes']:g} min {budget_unit}); the runs it did not name were kept as they were.")
    return "\n" + "\n".join(lines) + "\n" if lines else ""

"""report.md from report.json's data and the figure files; render() writes figures, report.md and report.json."""

from __future__ import annotations

import json
import os

from benchmarks.report.figures import draw_all
from benchmarks.report.labels import LABELS, task_counts
from benchmarks.report.tables import (peer_table, race_table, records_programs, results_table, throughput_tables,
                                      time_to_table)
from benchmarks.rerun import reruns_paragraph
from benchmarks.results_io import commit_label


def write_markdown(data: dict, out_dir: str, figures: dict[str, str]) -> str:
    """report.md from the JSON and the figure files."""
    s = data["settings"]
    few, many = task_counts(data)
    budget_notes = [LABELS[a] for a, r in data["algorithms"].items() if r["stopped_by_budget"]]
    notes = ([f"resumed after the stage '{s['resumed_after']}' of a killed run; the time counts both parts"]
             if s.get("resumed_after") else []) + (["the reruns below included"] if data.get("reruns") else [])
    resumed = f" ({'; '.join(notes)})" if notes else ""
    md = f"""# SEAC on the point-mass task: report

Made by `python -m benchmarks.report {' '.join(s['argv'])}` in {data['total_wall_s'] / 60:.1f} minutes{resumed} on
{data['machine']['cpu_count']} CPU cores ({data['machine']['machine']}, jax {data['machine']['jax_version']}, {', '.join(data['machine']['devices'])}).
Every number below is in `report.json`; `python -m benchmarks.report --from-json report.json` redraws it.
{reruns_paragraph(data.get("reruns", []), "benchmarks.report", "per algorithm", lambda a: LABELS[a])}{peers_rerun_note(data)}
Each algorithm trains its default preset (networks {', '.join(sorted({str(tuple(r['config']['actor_widths'])) for r in data['algorithms'].values()}))}; see docs/algorithms.md) with seeds {s['seeds']} vmapped in one program
(budget {s['budget_minutes']} min per algorithm{'; stopped by the budget: ' + ', '.join(budget_notes) if budget_notes else ''}).
Evaluations are deterministic (the policy's mean action). "{many} tasks" are fresh tasks from task seed
{s['tasks1000_seed']}, "{few} tasks" from task seed {s['tasks100_seed']}; every algorithm and seed meets the same tasks.
Rates and means are averaged over seeds. The paper's numbers (in brackets) are read off its figures
(one env, 1.2 M steps, friction 0.6 in its text but 0.18 in its code; see REFERENCE.md).

## Results

{results_table(data)}

![results table]({figures['table']})

Energy: the paper counts one unit per control step (the computation of one decision), so its
energy per task is the control-step count. The compute energy is an estimate, not a measurement:
decision FLOPs x control steps x {s['joules_per_flop']:.1e} J/FLOP (an embedded board of the Raspberry Pi 4
class: ~13 GFLOP/s float32 at ~4 W). The decision time is measured here: one NumPy decision of the
exported policy on one observation, times the mean control steps.

## Learning curves

![return]({figures['return']})

![task time]({figures['task_time']})

## Control rate through an episode (four example tasks, like the paper's Figure 4)

![control rate]({figures['control_rate']})

## Control steps per task over the same {few} tasks (like the paper's Figure 5)

![control steps]({figures['control_steps']})

## Time to solve: wall-clock seconds from start until the evaluation success first reached 90% / 95%

Ours: mean success over the seeds (all seeds train together, so this is the time for all of them);
"seed 0 to 95%" is seed 0's own evaluation, the one to compare with Brax's single seed.
Brax: one seed, its own evaluator (deterministic, {'16' if s['tiny'] else '1000'} envs, always 500 steps).
A time can only be as fine as the evaluations: the first one comes after compilation and one
chunk of training, the next ones at the interval shown (ours evaluate every `eval_every` env
steps of the preset, Brax a fixed number of times per run). A run that loads its programs from
the persistent compilation cache (an earlier run on this machine compiled them) reaches its first
evaluation sooner than a first run; {programs_note(data)}

{time_to_table(data)}
{race_section(data)}
{claims_section(data)}
## Peers on the same env and machine

Env steps/s and gradient updates/s over each whole training run (evaluations and compilation
included; ours counts all seeds). Brax's trainers use our default preset's settings where they have
one; its auto-reset restarts an env on the task it first drew, ours draws a fresh task.
The single-env Python loop steps one env at a time from Python with a jitted step (the authors'
way); its updates/s (*) is one jitted paper-preset (256, 256) SAC update at a time, and its time to
95% is an estimate: our SEAC's env steps to 95% at the loop's step rate, plus our updates-per-step
ratio of updates at the loop's update rate.

{peer_table(data)}

## Throughput (`benchmarks/env_throughput.py`, `benchmarks/train_throughput.py`, `benchmarks/scale.py`)

{throughput_tables(data)}
"""
    path = os.path.join(out_dir, "report.md")
    with open(path, "w") as f:
        f.write(md)
    return path


def peers_rerun_note(data: dict) -> str:
    """The Brax trainers a rerun ran again beside the algorithms it named (they take those presets), or nothing."""
    again = [name.replace("_", " ") for r in data.get("reruns", []) for name in r.get("peers", [])]
    if not again:
        return ""
    return (f"Brax's trainers set beside those algorithms ran again with them, as they take our presets' settings: "
            f"{', '.join(again)}.\n")


def programs_note(data: dict) -> str:
    """Where the time-to-solve table says which runs loaded their programs, or that this report did not record it."""
    if records_programs(data):
        return "the last column counts the programs each run loaded and compiled."
    return "this report did not record which runs did (reports made since the count exists do)."


def race_section(data: dict) -> str:
    """The race to 95% (``benchmarks.race``: one seed each, nothing compiled), or nothing."""
    if "race" not in data:
        return ""
    r = data["race"]
    source = f"From `{r['source']}`, made" if r.get("source") else "Made"
    return f"""
## The race to {r['level']:.0%} success: one seed per run, nothing compiled (`python -m benchmarks.race`)

The times above are not a race: ours trains all its seeds at once and evaluates PPO every 2 M
env steps. Here each trainer runs one seed at a time in a fresh process with nothing compiled (ours
with an empty compilation cache, then again with the cache that run filled, as a second run
finds it), both evaluate {'16' if r['tiny'] else '1 000'} fresh tasks at the same env steps (ours at the spacing of
Brax's evaluations), and each stops at its first evaluation at or above {r['level']:.0%} (budget
{r['budget_s'] / 60:.3g} min). A time runs from the trainer's call until that evaluation's result is known.
{source} on {r['cpu_count']} CPU cores{_race_commits(r)}.

{race_table(r)}
"""


def _race_commits(race: dict) -> str:
    """Where the race's rows ran: at one commit, or (rows kept by ``race --keep``) at each
    commit with its algorithms; empty outside git."""
    by_commit: dict[str | None, list[str]] = {}
    for row in race["rows"]:
        names = by_commit.setdefault(commit_label(row.get("code", race.get("code"))), [])
        if LABELS[row["algo"]] not in names:
            names.append(LABELS[row["algo"]])
    if len(by_commit) == 1:
        commit = next(iter(by_commit))
        return f" at commit {commit}" if commit else ""
    return " at commits " + ", ".join(f"{c or 'outside git'} ({', '.join(names)})" for c, names in by_commit.items())


def claims_section(data: dict) -> str:
    """The claims' verdicts (``--claims claims.json``, made by ``python -m benchmarks.claims``), or nothing."""
    if "claims" not in data:
        return ""
    from benchmarks.claims.markdown import claims_table, verdict_matrix

    c = data["claims"]
    s = c["settings"]
    reruns = "".join(f" Trained again: {', '.join(r['runs'])} on {r['date']} "
                     f"(commit {commit_label(r['code']) or 'outside git'})." for r in c.get("reruns", []))
    return f"""
## The paper's claims, tested with seeds (`python -m benchmarks.claims`)

From `{c['source']}` ({s['seeds']} seeds per algorithm on the default physics, {s['condition_seeds']} per run of a
breaking condition, 95% intervals over seeds; how they are judged: docs/claims.md).{reruns}

{claims_table(c['claims']['default'])}

{verdict_matrix(c['claims'])}
"""


def render(data: dict, out_dir: str) -> dict[str, str]:
    """Figures, report.md and report.json into ``out_dir``; returns the figure files."""
    os.makedirs(out_dir, exist_ok=True)
    figures = draw_all(data, out_dir)
    write_markdown(data, out_dir, figures)
    with open(os.path.join(out_dir, "report.json"), "w") as f:
        json.dump(data, f)
    return figures

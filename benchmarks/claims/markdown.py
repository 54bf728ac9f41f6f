"""claims.md from claims.json's data: the verdicts, the numbers behind them and the trade-off figure."""

from __future__ import annotations

import json
import shlex
import os

from benchmarks.claims.intervals import Interval, mean_interval
from benchmarks.claims.runs import CONDITIONS, setting_rows
from benchmarks.claims.verdicts import RETURN_MARGIN, STEPS, TIME, TIME_MARGIN_S, values
from benchmarks.rerun import reruns_paragraph

CLAIM_TITLES = {
    "fewer_steps": "1. SEAC needs fewer control steps than SAC at 5 Hz",
    "task_time": "2. at no cost in task time",
    "return": "3. SEAC's return is at least SAC's and PPO's",
    "durations": "4. durations go long-then-short as the goal nears",
}
COLUMNS = (("success_rate", "success", 3), (STEPS, "control steps / solved task", 3),
           (TIME, "time / solved task, s", 3), ("mean_return", "return", 3), ("mean_task_time", "time / task, s", 3))


def _iv(d: dict | None, digits: int = 3, scale: float = 1.0, unit: str = "") -> str:
    """An interval from claims.json as text (``scale``: e.g. 100 for percent)."""
    if d is None or d["mean"] is None:
        return "-"
    nan = float("nan")
    iv = Interval(d["mean"] * scale, (nan if d["low"] is None else d["low"]) * scale,
                  (nan if d["high"] is None else d["high"]) * scale, d["n"])
    return iv.text(digits) + unit


def _measured(claim: str, m: dict) -> str:
    """One cell: what a candidate measured for a claim."""
    if claim == "fewer_steps":
        return f"{_iv(m['candidate'])} vs {_iv(m['baseline'])} steps: {_iv(m['cut'], 2, 100, '%')} fewer"
    if claim == "task_time":
        return f"{_iv(m['candidate'])} vs {_iv(m['baseline'])} s: difference {_iv(m['difference'], 2)} s"
    if claim == "return":
        return f"{_iv(m['candidate'])}; minus " + ", ".join(f"{k}'s {_iv(m['baseline'][k])}: {_iv(d, 2)}"
                                                              for k, d in m["difference"].items())
    steps = ", ".join(_iv(s, 2) for s in m["by_step"] if s is not None)
    return (f"first - last {_iv(m['first_minus_last'], 2)} s; correlation with distance "
            f"{_iv(m['distance_correlation'], 2)}; mean duration by step {steps} s")


def claims_table(judged: dict) -> str:
    """Claim | paper | each candidate's measurement | verdict (the candidates that pass it)."""
    lines = ["| claim | paper | measured (mean [95% interval over seeds]) | verdict |", "| --- | --- | --- | --- |"]
    for claim, j in judged.items():
        measured = "<br>".join(f"**{name}**: {_measured(claim, m)}" for name, m in j["measured"].items())
        passed = f" ({', '.join(j['passed_by'])})" if j["verdict"] != "holds" and j["passed_by"] else ""
        lines.append(f"| {CLAIM_TITLES[claim]} | {j['paper']} | {measured} | **{j['verdict']}**{passed} |")
    return "\n".join(lines)


# The default physics' runs side by side (the README's table): run -> column label, and each
# row's key, label with the paper's number, and digits.
SIDE_BY_SIDE_RUNS = {"default/seac": "SEAC", "default/sac": "SAC (5 Hz)", "default/ppo": "PPO (5 Hz)",
                     "default/seac+moseac": "SEAC + MOSEAC"}
SIDE_BY_SIDE_ROWS = (("success_rate", "success", 3), (STEPS, "control steps (paper: SEAC median 3, SAC 4)", 3),
                     (TIME, "task time, s (paper: both ~0.9)", 3), ("mean_return", "return (paper: 95, 92.5, 91)", 3))


def side_by_side_table(runs: dict) -> str:
    """The default physics' four runs as columns, their mean [95% interval over seeds] per row."""
    lines = ["| default physics | " + " | ".join(SIDE_BY_SIDE_RUNS.values()) + " |",
             "| --- | " + " | ".join("---:" for _ in SIDE_BY_SIDE_RUNS) + " |"]
    for key, label, digits in SIDE_BY_SIDE_ROWS:
        cells = [mean_interval(values(runs[name]["rows"], key)).text(digits) for name in SIDE_BY_SIDE_RUNS]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def runs_table(runs: dict) -> str:
    """Every run: condition, variant, seeds and the four summaries with intervals."""
    head = "| condition | variant | seeds | " + " | ".join(label for _, label, _ in COLUMNS) + " | env steps | wall |"
    lines = [head, "| --- | --- | ---: | " + " | ".join("---:" for _ in COLUMNS) + " | ---: | ---: |"]
    for name, r in runs.items():
        for setting, rows in setting_rows(r).items():
            cells = [mean_interval(values(rows, key)).text(digits) for key, _, digits in COLUMNS]
            cap = f" of {r['budget_s'] / 60:g} min" if "budget_s" in r else ""
            budget = f" (stopped by its budget{cap})" if r["stopped_by_budget"] else f" (budget{cap})" if cap else ""
            lines.append(f"| {r['condition']} | {r['variant']}{' ' + setting if setting else ''} | {len(rows)} | "
                         + " | ".join(cells) + f" | {rows[0]['env_steps']:,} | {r['wall_s']:.0f} s{budget} |")
    return "\n".join(lines)


def verdict_matrix(claims: dict) -> str:
    """Conditions x claims: the verdict of each (and who passes it)."""
    lines = ["| condition | " + " | ".join(CLAIM_TITLES[c].split(" ", 1)[0] + " " + c.replace("_", " ")
                                            for c in CLAIM_TITLES) + " |",
             "| --- | " + " | ".join("---" for _ in CLAIM_TITLES) + " |"]
    for condition, judged in claims.items():
        cells = []
        for c in CLAIM_TITLES:
            j = judged[c]
            who = f" ({', '.join(j['passed_by'])})" if j["verdict"] != "holds" and j["passed_by"] else ""
            cells.append(j["verdict"] + who)
        lines.append(f"| {condition}: {CONDITIONS[condition].about} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def tradeoff_figure(data: dict, out_dir: str) -> str | None:
    """SEAC's task time against control steps over the reward-weight sweep, with SAC's and the paper's points."""
    try:
        from seac_jax import plot
    except ImportError:
        return None
    runs = data["runs"]
    sweep = runs["default/seac sweep"]
    fields = list(sweep["sweep"])
    base = [dict(row, **{f: data["runs"]["default/seac"]["config"]["env"].get(f, row.get(f)) for f in fields})
            for row in runs["default/seac"]["rows"]]
    sac = runs["default/sac"]["rows"]
    marks = {"SAC (5 Hz), ours": (mean_interval(values(sac, TIME)).mean, mean_interval(values(sac, STEPS)).mean),
             "paper's SEAC (0.9 s, median 3)": (0.9, 3.0)}
    moseac = runs["default/seac+moseac"]["rows"]
    marks["SEAC+MOSEAC, ours"] = (mean_interval(values(moseac, TIME)).mean, mean_interval(values(moseac, STEPS)).mean)
    ax = plot.tradeoff(base + sweep["rows"], x=TIME, y=STEPS, by=fields, mark=marks, label="SEAC over the sweep")
    ax.set_title("SEAC's trade-off: task time vs control steps (default physics)")
    return os.path.basename(plot.save(ax.figure, os.path.join(out_dir, "tradeoff.png")))


def render(data: dict, out_dir: str) -> None:
    """Write claims.json, the figure and claims.md into ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "claims.json"), "w") as f:
        json.dump(data, f, indent=1)
    figure = tradeoff_figure(data, out_dir)
    with open(os.path.join(out_dir, "claims.md"), "w") as f:
        f.write(write_markdown(data, figure))


def _pending(data: dict) -> str:
    """A paragraph naming the runs a page drawn from partial.json still lacks (empty if none)."""
    if not data.get("pending"):
        return ""
    return (f"\n**Partial:** drawn from `partial.json` with {len(data['pending'])} run(s) still to train "
            f"({', '.join(data['pending'])}); the conditions they belong to are left out. `--resume` trains them.\n")


def write_markdown(data: dict, figure: str | None) -> str:
    """claims.md's text."""
    s, m = data["settings"], data["machine"]
    reruns_too = " (the reruns below included)" if data.get("reruns") else ""
    conditions = [c for c in data["claims"] if c != "default"]
    picture = f"![trade-off]({figure})\n" if figure else "(matplotlib is not installed: no figure)\n"
    return f"""# The paper's claims, tested with seeds

Made by `python -m benchmarks.claims {shlex.join(s['argv'])}` in {data['total_wall_s'] / 60:.1f} minutes{reruns_too} on
{m['cpu_count']} CPU cores ({m['machine']}, jax {m['jax_version']}). Every number is in `claims.json`;
`python -m benchmarks.claims --from-json claims.json` redraws this page.
{reruns_paragraph(data.get("reruns", []), "benchmarks.claims", "a run")}{_pending(data)}
Seeds: {s['seeds']} per algorithm on the default physics, {s['sweep_seeds']} per setting of the sweep, {s['condition_seeds']}
per run of a breaking condition; the seeds of a run are vmapped in one program (budget {s['budget_minutes']} min a run).
Every seed is evaluated deterministically on 1000 fresh tasks (seed s of every algorithm meets the same
tasks); control steps and task time are per solved task (the few time-outs, 500 steps each, would
dominate a mean over all tasks; the last column has that mean). Intervals are 95% over seeds (Student's t for a mean, Welch's for a difference); the durations are
read off 100 example tasks per seed. A claim *holds* when its interval lies on its side (task time within
{TIME_MARGIN_S} s of SAC's, return within {RETURN_MARGIN} of the other's); *holds with a change* when plain SEAC fails
it but SEAC with MOSEAC's adaptive reward or other reward weights passes it (named in brackets);
otherwise it *does not hold*.

## On the default physics

{claims_table(data['claims']['default'])}

## The trade-off between control steps and task time (SEAC's reward weights)

{picture}
## Where the claims break

{verdict_matrix({c: data['claims'][c] for c in ['default', *conditions]})}

{chr(10).join(f"### {c}{chr(10)}{chr(10)}{claims_table(data['claims'][c])}{chr(10)}" for c in conditions)}
## Every run

{runs_table(data['runs'])}
"""

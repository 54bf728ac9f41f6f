"""The paper's four claims, judged from per-seed results with 95% intervals.

A claim *holds* when the interval lies on its side (within the stated margin for "no
worse" claims); it *holds with a change* when plain SEAC fails it but SEAC with a change
(MOSEAC's adaptive reward, or other reward weights from the sweep) passes it; otherwise it
*does not hold*. With one seed there is no interval and nothing is settled.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from benchmarks.claims.intervals import Interval, difference_interval, mean_interval

HOLDS, CHANGED, FAILS, UNSETTLED = "holds", "holds with a change", "does not hold", "not settled (one seed)"
TIME_MARGIN_S = 0.02
"""Task-time difference that still counts as "no cost": 2% of the paper's ~0.9 s tasks."""
RETURN_MARGIN = 0.5
"""Return difference that still counts as "at least": half a percent of the goal reward."""
PAPER = {
    "fewer_steps": "about 25% fewer control steps than SAC (median 3 vs 4)",
    "task_time": "the same task time as SAC (both about 0.9 s)",
    "return": "a return at least SAC's and PPO's (95 vs 92.5 and 91)",
    "durations": "one or two long steps (0.6-0.8 s), then shorter ones (0.3, 0.2, 0.1 s) near the goal",
}

STEPS, TIME = "solved_control_steps", "solved_task_time"
"""Claims 1 and 2 compare control steps and task time per solved task (each seed's mean over
the tasks it solved): a mean over every task is dominated by its rare time-outs (500 steps
each); each seed's success rate is in the runs table beside it."""

Rows = Sequence[Mapping]
"""Per-member rows of one run (``seac_jax.experiment`` tables), one per seed."""


def values(rows: Rows, key: str) -> list[float]:
    """One number per seed: ``row[key]``, or ``row['durations'][key]``."""
    return [float(row["durations"][key] if key in row.get("durations", {}) else row[key]) for row in rows]


def _judged(passed: list[tuple[str, bool | None]]) -> str:
    """The verdict from (candidate, passed?) in order, plain SEAC first."""
    if any(ok is None for _, ok in passed[:1]):
        return UNSETTLED
    if passed[0][1]:
        return HOLDS
    return CHANGED if any(ok for _, ok in passed[1:]) else FAILS


def _below(interval: Interval, bound: float) -> bool | None:
    """Whether the whole interval lies below ``bound`` (None: no interval)."""
    return None if math.isnan(interval.high) else interval.high < bound


def _above(interval: Interval, bound: float) -> bool | None:
    """Whether the whole interval lies above ``bound`` (None: no interval)."""
    return None if math.isnan(interval.low) else interval.low > bound


def fewer_steps(candidate: Rows, sac: Rows) -> dict:
    """Claim 1: fewer control steps per solved task than SAC (the relative cut, interval scaled by SAC's mean)."""
    d = difference_interval(values(candidate, STEPS), values(sac, STEPS))
    base = mean_interval(values(sac, STEPS)).mean
    cut = Interval(-d.mean / base, -d.high / base, -d.low / base, d.n)
    return {"passed": _below(d, 0.0), "difference": d.to_json(), "cut": cut.to_json(),
            "candidate": mean_interval(values(candidate, STEPS)).to_json(),
            "baseline": mean_interval(values(sac, STEPS)).to_json()}


def same_task_time(candidate: Rows, sac: Rows) -> dict:
    """Claim 2: a time per solved task no longer than SAC's (within TIME_MARGIN_S), with fewer steps."""
    d = difference_interval(values(candidate, TIME), values(sac, TIME))
    steps = fewer_steps(candidate, sac)
    time_ok = _below(d, TIME_MARGIN_S)
    passed = None if time_ok is None else bool(time_ok and steps["passed"])
    return {"passed": passed, "difference": d.to_json(),
            "candidate": mean_interval(values(candidate, TIME)).to_json(),
            "baseline": mean_interval(values(sac, TIME)).to_json(),
            "fewer_steps": steps["passed"]}


def return_at_least(candidate: Rows, others: Mapping[str, Rows]) -> dict:
    """Claim 3: a return at least every other algorithm's (within RETURN_MARGIN)."""
    diffs = {name: difference_interval(values(candidate, "mean_return"), values(rows, "mean_return"))
             for name, rows in others.items()}
    verdicts = [_above(d, -RETURN_MARGIN) for d in diffs.values()]
    passed = None if any(v is None for v in verdicts) else all(verdicts)
    return {"passed": passed, "difference": {k: d.to_json() for k, d in diffs.items()},
            "candidate": mean_interval(values(candidate, "mean_return")).to_json(),
            "baseline": {k: mean_interval(values(rows, "mean_return")).to_json() for k, rows in others.items()}}


def long_then_short(candidate: Rows) -> dict:
    """Claim 4: the first step is longer than the last, and durations shorten as the goal nears."""
    first_last = mean_interval(values(candidate, "first_minus_last"))
    corr = mean_interval(values(candidate, "distance_correlation"))
    a, b = _above(first_last, 0.0), _above(corr, 0.0)
    passed = None if a is None or b is None else bool(a and b)
    by_step = [[row["durations"]["by_step"][k] for row in candidate if row["durations"]["by_step"][k] is not None]
               for k in range(len(candidate[0]["durations"]["by_step"]))]
    return {"passed": passed, "first_minus_last": first_last.to_json(), "distance_correlation": corr.to_json(),
            "by_step": [mean_interval(v).to_json() if v else None for v in by_step]}


def judge(candidates: Mapping[str, Rows], sac: Rows, others: Mapping[str, Rows]) -> dict:
    """Every claim for each candidate (plain SEAC first, then its changes), with a verdict per claim.

    ``others``: the algorithms claim 3 compares with (SAC, and PPO where it was run).
    """
    tests = {
        "fewer_steps": lambda rows: fewer_steps(rows, sac),
        "task_time": lambda rows: same_task_time(rows, sac),
        "return": lambda rows: return_at_least(rows, others),
        "durations": long_then_short,
    }
    out = {}
    for claim, test in tests.items():
        measured = {name: test(rows) for name, rows in candidates.items()}
        passed = [(name, m["passed"]) for name, m in measured.items()]
        out[claim] = {"paper": PAPER[claim], "verdict": _judged(passed), "measured": measured,
                      "passed_by": [name for name, ok in passed if ok]}
    return out

"""95% intervals over seeds: of one mean (Student's t) and of a difference of two means (Welch).

Each seed is one independent training run, so a claim's spread is the spread of per-seed
numbers (every seed evaluated on 1000 fresh tasks), not that of tasks within one run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy import stats

LEVEL = 0.95
"""Coverage of every interval in the claims."""


class Interval(NamedTuple):
    """A mean with its 95% interval; low/high are NaN with fewer than two seeds."""

    mean: float
    low: float
    high: float
    n: int
    """Seeds behind it (of the smaller group for a difference)."""

    def to_json(self) -> dict:
        """Plain floats (NaN becomes None)."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in self._asdict().items()}

    def text(self, digits: int = 3) -> str:
        """``mean [low, high]`` with ``digits`` significant digits of the larger of the mean
        and the interval's width (the same decimals for all three, at most 4), the mean
        alone without an interval, "-" without a mean (no seed solved a task)."""
        if math.isnan(self.mean):
            return "-"
        width = 0.0 if math.isnan(self.low) else self.high - self.low
        scale = max(abs(self.mean), width)
        decimals = 0 if scale == 0 else min(4, max(0, digits - 1 - math.floor(math.log10(scale))))
        if math.isnan(self.low):
            return f"{self.mean:.{decimals}f}"
        return f"{self.mean:.{decimals}f} [{self.low:.{decimals}f}, {self.high:.{decimals}f}]"


def mean_interval(values: Sequence[float], level: float = LEVEL) -> Interval:
    """The mean of ``values`` (one per seed) with its Student-t interval."""
    x = np.asarray(values, np.float64)
    n = len(x)
    if n == 0:
        raise ValueError("mean_interval needs at least one value")
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, math.nan, math.nan, n)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


def difference_interval(a: Sequence[float], b: Sequence[float], level: float = LEVEL) -> Interval:
    """mean(a) - mean(b) with Welch's interval (independent seeds, unequal variances)."""
    x, y = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if len(x) == 0 or len(y) == 0:
        raise ValueError("difference_interval needs values on both sides")
    diff = float(x.mean() - y.mean())
    n = min(len(x), len(y))
    if len(x) < 2 or len(y) < 2:
        return Interval(diff, math.nan, math.nan, n)
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    se = math.sqrt(vx + vy)
    if se == 0.0:
        return Interval(diff, diff, diff, n)
    dof = (vx + vy) ** 2 / (vx**2 / (len(x) - 1) + vy**2 / (len(y) - 1))
    half = float(stats.t.ppf(0.5 + level / 2, dof) * se)
    return Interval(diff, diff - half, diff + half, n)

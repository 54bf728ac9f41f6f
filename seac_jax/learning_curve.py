"""Reading learning curves: when a run (or the mean of its seeds) first reached a level."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np


# Success rates arrive as float32 means (ours and Brax's): 950 of 1 000 is 0.949999988, so a
# rate counts as reaching a level within this, far below one task in a million.
RATE_TOLERANCE = 1e-6


def reaches(rate, level: float) -> bool:
    """Whether a success rate (a float32 mean of per-task outcomes) is at or above ``level``."""
    return bool(rate >= level - RATE_TOLERANCE)


def first_reaching(
    points: Iterable[Mapping], level: float, *, seed: int | None = None, at: str = "wall_time", value: str = "success_rate"
) -> float | None:
    """``point[at]`` of the first point whose ``point[value]`` reached ``level``, else None.

    ``point[value]`` is a number or one number per seed; with several seeds their mean is
    compared, or only seed ``seed``'s when it is given.
    """
    for point in points:
        values = np.atleast_1d(np.asarray(point[value], dtype=np.float64))
        reached = values[seed] if seed is not None else values.mean()
        if reaches(reached, level):
            return point[at]
    return None

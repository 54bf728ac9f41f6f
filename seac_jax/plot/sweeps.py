"""A sweep's trade-off between two evaluation summaries (e.g. control steps and task time)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from seac_jax.plot.canvas import axes_or_new
from seac_jax.plot.labels import axis_label, setting_label

if TYPE_CHECKING:
    from matplotlib.axes import Axes

_MARKERS = ("*", "P", "X", "D", "^", "v")


def settings(table: Sequence[Mapping], x: str, y: str, by: str | Sequence[str]) -> list[tuple[tuple, np.ndarray]]:
    """(setting, its rows' (x, y) values) per setting, in the order of ``by``.

    A setting is the value of ``by`` (or the tuple of values of several names); its rows
    are its seeds, and a seed twice in one setting means ``by`` leaves out a swept field.
    """
    names = (by,) if isinstance(by, str) else tuple(by)
    if not table:
        raise ValueError("the table has no rows")
    for i, row in enumerate(table):
        missing = [name for name in (x, y, *names) if name not in row]
        if missing:
            raise ValueError(f"row {i} lacks {', '.join(map(repr, missing))}; it has {', '.join(row)}")
    groups: dict[tuple, list[Mapping]] = {}
    for row in table:
        groups.setdefault(tuple(row[name] for name in names), []).append(row)
    out = []
    for setting in sorted(groups):
        rows = groups[setting]
        seeds = [row["seed"] for row in rows if "seed" in row]
        if len(set(seeds)) < len(seeds):
            raise ValueError(f"several rows of one seed at {setting_label(names, setting)}: the table sweeps more "
                             f"fields than by={by!r} names (pass them all, e.g. by=('alpha_energy', 'alpha_time'))")
        out.append((setting, np.array([[row[x], row[y]] for row in rows], np.float64)))
    return out


def tradeoff(
    table: Sequence[Mapping],
    x: str = "mean_task_time",
    y: str = "mean_control_steps",
    by: str | Sequence[str] = "alpha_energy",
    ax: Axes | None = None,
    mark: Mapping[str, tuple[float, float]] | None = None,
    *,
    label: str | None = None,
    color: str | None = None,
) -> Axes:
    """Each setting's seed mean of ``x`` and ``y``, min-max bars over seeds, joined in the order of ``by``.

    Args:
      table: one row per (seed, setting): ``seed``, the swept fields and the final
        evaluation's summary (``seac_jax.rollout.summarize``'s keys).
      x, y: the summary keys on the axes.
      by: the swept field (or fields) a setting is, and the order the points are joined in;
        each point is annotated with its setting.
      ax: Axes to draw into; a new figure otherwise.
      mark: label -> (x, y) reference points in the axes' units (e.g. the paper's).
      label, color: of this sweep's line, to set several sweeps on one Axes.

    Returns:
      The Axes; its first line (on a fresh Axes) holds the settings' means.
    """
    names = (by,) if isinstance(by, str) else tuple(by)
    groups = settings(table, x, y, names)
    means = np.array([values.mean(axis=0) for _, values in groups])
    several = any(values.shape[0] > 1 for _, values in groups)
    ax = axes_or_new(ax, (6.4, 4.8))
    line, = ax.plot(means[:, 0], means[:, 1], "-o", color=color, ms=5,
                    label=(label or "seeds' mean") + (" (bars: min-max over seeds)" if several else ""))
    if several:
        low = np.array([values.min(axis=0) for _, values in groups])
        high = np.array([values.max(axis=0) for _, values in groups])
        ax.errorbar(means[:, 0], means[:, 1], xerr=[means[:, 0] - low[:, 0], high[:, 0] - means[:, 0]],
                    yerr=[means[:, 1] - low[:, 1], high[:, 1] - means[:, 1]], fmt="none",
                    ecolor=line.get_color(), alpha=0.6, capsize=2)
    for (setting, _), point in zip(groups, means):
        ax.annotate(setting_label(names, setting), point, xytext=(5, 4), textcoords="offset points", fontsize=7,
                    color=line.get_color())
    for i, (name, (mark_x, mark_y)) in enumerate((mark or {}).items()):
        ax.plot([mark_x], [mark_y], _MARKERS[i % len(_MARKERS)], color="k", ms=9, ls="none", label=name)
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(y))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax

"""Learning curves: an evaluation metric against env steps or wall time, one line per run."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from seac_jax.plot.canvas import axes_or_new, pyplot
from seac_jax.plot.histories import MEMBER_KEYS, POSITION_KEYS, flat_points
from seac_jax.plot.labels import axis_label

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

BAND = "min-max over seeds"


def _available(points: list[dict], x: str) -> list[str]:
    """The metrics the points hold (numbers or per-seed lists), ``x`` left out."""
    names = []
    for name, value in points[0].items():
        if name not in (*POSITION_KEYS, *MEMBER_KEYS) and name != x and np.asarray(value).dtype.kind in "biuf":
            names.append(name)
    return names


def seed_stats(
    history: Any, metric: str, x: str = "env_steps", label: str = "history"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """(x, the seeds' mean, min, max) of ``metric`` at every point of a history, and the seed count."""
    points = flat_points(history)
    if not points:
        empty = np.zeros(0)
        return empty, empty, empty, empty, 0
    for name in (x, metric):
        missing = [i for i, p in enumerate(points) if name not in p]
        if missing:
            raise ValueError(f"{label}: unknown {'x' if name == x else 'metric'} {name!r} (not in point {missing[0]}); "
                             f"available metrics: {', '.join(_available(points, x))}; x: {', '.join(POSITION_KEYS)}")
    xs = np.array([p[x] for p in points], np.float64)
    values = [np.atleast_1d(np.asarray(p[metric], np.float64)) for p in points]
    mean = np.array([v.mean() for v in values])
    low = np.array([v.min() for v in values])
    high = np.array([v.max() for v in values])
    return xs, mean, low, high, max(v.size for v in values)


def _set_scale(ax: Axes, scale: str | tuple[str, dict] | None) -> None:
    if scale is None:
        return
    name, options = (scale, {}) if isinstance(scale, str) else scale
    ax.set_yscale(name, **options)


def learning_curves(
    curves: Mapping[str, Any],
    metric: str = "success_rate",
    x: str = "env_steps",
    ax: Axes | None = None,
    *,
    styles: Mapping[str, Mapping] | None = None,
    band: bool = True,
    log_x: bool = False,
    y_scale: str | tuple[str, dict] | None = None,
    y_window: tuple[float, float] | None = None,
    legend: bool | Mapping = True,
) -> Axes:
    """The seeds' mean of ``metric`` against ``x`` for each run, with a min-max band over seeds.

    Args:
      curves: label -> history (``seac_jax.plot.histories``: the loop's lines, metrics.jsonl
        rows or its path, the report's curve points); a history of several seeds holds
        per-seed lists (for a sweep, one history per setting: ``split_settings``).
      metric: an evaluation key (``seac_jax.rollout.summarize``) or a numeric log key.
      x: ``"env_steps"`` or ``"wall_time"`` (or ``"updates"``).
      ax: Axes to draw into; a new figure otherwise.
      styles: label -> matplotlib line options (``color``, ``ls``, ``lw``); ``band: False``
        there leaves that run's band out.
      band: draw the band (only a run of several seeds has one): the seeds' min to max.
      log_x: a log x axis; points at x <= 0 are left out and the axis starts just before
        the first point drawn (inside ``y_window`` when it is given).
      y_scale: a y scale name, or (name, options), e.g. ``("symlog", {"linthresh": 100})``.
      y_window: y limits to zoom into.
      legend: True: a legend, titled with what the band is when one is drawn; a mapping:
        ``Axes.legend``'s options as given; False: none.

    Returns:
      The Axes.
    """
    styles = styles or {}
    ax = axes_or_new(ax, (6.4, 4.4))
    firsts, banded = [], False
    for label, history in curves.items():
        xs, mean, low, high, seeds = seed_stats(history, metric, x, label)
        if log_x:
            kept = xs > 0
            xs, mean, low, high = xs[kept], mean[kept], low[kept], high[kept]
        if not xs.size or not np.isfinite(mean).any():
            continue
        style = dict(styles.get(label, {}))
        with_band = style.pop("band", True) and band and seeds > 1
        line, = ax.plot(xs, mean, **({"lw": 2} | style | {"label": label}))
        if with_band:
            ax.fill_between(xs, low, high, color=line.get_color(), alpha=0.2, lw=0)
            banded = True
        inside = (mean >= y_window[0]) & (mean <= y_window[1]) if y_window else np.ones(xs.size, bool)
        if inside.any():
            firsts.append(xs[inside][0])
    if log_x:
        ax.set_xscale("log")
        if firsts:
            ax.set_xlim(left=0.6 * min(firsts))
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(metric))
    ax.grid(alpha=0.3, which="both")
    if y_window:
        ax.set_ylim(*y_window)
    else:
        _set_scale(ax, y_scale)
    if isinstance(legend, Mapping):
        ax.legend(**legend)
    elif legend:
        ax.legend(title=f"band: {BAND}" if banded else None, fontsize=8)
    return ax


def learning_curves_zoomed(
    curves: Mapping[str, Any],
    metric: str,
    window: tuple[float, float],
    x: str = "env_steps",
    *,
    styles: Mapping[str, Mapping] | None = None,
    y_scale: str | tuple[str, dict] | None = None,
    suptitle: str | None = None,
    legend: bool | Mapping = True,
) -> Figure:
    """Two panels of ``learning_curves`` on a log x axis: every evaluation, and a zoom on ``window``.

    ``y_scale`` applies to the left panel; the legend (see ``learning_curves``) is drawn
    there. The default title names the band (min-max over seeds).
    """
    fig, (full, zoom) = pyplot().subplots(1, 2, figsize=(12, 4.4))
    common = dict(metric=metric, x=x, styles=styles, log_x=True)
    learning_curves(curves, ax=full, y_scale=y_scale, legend=legend, **common)
    learning_curves(curves, ax=zoom, y_window=window, legend=False, **common)
    label = axis_label(metric)
    full.set_title("all evaluations")
    zoom.set_title(f"zoom on the converged {label.split('(')[0].replace('average ', '').strip()}s")
    fig.suptitle(suptitle or f"{label} vs {axis_label(x).split('(')[0].strip()} (band: {BAND})")
    return fig

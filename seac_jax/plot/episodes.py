"""One episode in the world and the duration of each of its control steps (the paper's Figure 4)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from seac_jax.env_params import EnvParams
from seac_jax.plot.canvas import pyplot

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

# What a trace of ``seac_jax.evaluate --trace`` holds: the task, then one entry per control
# step (the position at the step's end, in m, and the step's duration, in s).
TRACE_KEYS = ("start", "goal", "obstacle", "positions", "durations")
# The world's geometry: from ``params``, else from the trace, else EnvParams' defaults.
GEOMETRY = ("world_half_size", "goal_radius", "obstacle_radius", "max_duration")


def _check(trace: Any, label: str) -> Mapping:
    """The trace itself, or a ValueError naming what it lacks."""
    if not isinstance(trace, Mapping):
        raise TypeError(f"{label}: a trace is a dict with {', '.join(TRACE_KEYS)}, got {type(trace).__name__}")
    missing = [key for key in TRACE_KEYS if key not in trace]
    if missing:
        raise ValueError(f"{label}: the trace lacks {', '.join(missing)} (a trace of seac_jax.evaluate --trace "
                         f"holds {', '.join(TRACE_KEYS)}); it has {', '.join(trace) or 'nothing'}")
    if len(trace["positions"]) != len(trace["durations"]):
        raise ValueError(f"{label}: {len(trace['positions'])} positions but {len(trace['durations'])} durations "
                         "(one of each per control step)")
    return trace


def _traces(trace: Any) -> dict[str | None, Mapping]:
    """Label -> trace: a mapping of traces as given, one trace under no label."""
    if isinstance(trace, Mapping) and all(key in trace for key in TRACE_KEYS[:3]):
        return {None: _check(trace, "trace")}
    if not isinstance(trace, Mapping) or not trace:
        raise TypeError("episode() takes one trace (a dict) or a non-empty mapping label -> trace of the same task")
    return {label: _check(t, str(label)) for label, t in trace.items()}


def _geometry(task: Mapping, params: EnvParams | Mapping | None) -> dict[str, float]:
    defaults = EnvParams()
    given = params if isinstance(params, Mapping) else {}
    if params is not None and not isinstance(params, Mapping):
        given = {name: getattr(params, name) for name in GEOMETRY}
    return {name: float(given.get(name, task.get(name, getattr(defaults, name)))) for name in GEOMETRY}


def episode(
    trace: Mapping | Mapping[str, Mapping],
    ax: Axes | Sequence[Axes] | None = None,
    *,
    params: EnvParams | Mapping | None = None,
    styles: Mapping[str, Mapping] | None = None,
    title: str | None = None,
    annotate: bool | None = None,
    duration_legend: bool = True,
) -> Figure | Axes:
    """An episode's path in the world (start, goal, obstacle, a marker per control step) and its step durations.

    Args:
      trace: one trace as ``seac_jax.evaluate --trace`` writes it (start, goal, obstacle,
        the position after each control step, each step's duration in s), or a mapping
        label -> trace of the same task, drawn side by side (paths overlaid, bars grouped).
      ax: None (a new figure: the world above, the durations below), a pair (world Axes,
        durations Axes), or one Axes (the world only).
      params: ``EnvParams`` (or a mapping) for the world's size, the discs' radii and the
        longest step; otherwise the trace's own such keys, else EnvParams' defaults. The
        world panel's frame is the walls, at +-world_half_size.
      styles: label -> matplotlib options (``color``) of each path and its bars.
      title: the world panel's title.
      annotate: write each step's duration beside the point it ends at (default: when one
        trace is drawn).
      duration_legend: a legend in the durations panel (when the traces have labels).

    Returns:
      The Figure (two panels), or the Axes when ``ax`` is one Axes.
    """
    traces = _traces(trace)
    styles = styles or {}
    task = next(iter(traces.values()))
    geometry = _geometry(task, params)
    if ax is None:
        fig, (world, bars) = pyplot().subplots(2, 1, figsize=(5.5, 8.0), gridspec_kw={"height_ratios": [3, 2]})
    elif isinstance(ax, Sequence):
        world, bars = ax
    else:
        world, bars = ax, None
    _world(world, task, traces, geometry, styles, annotate if annotate is not None else len(traces) == 1)
    if title:
        world.set_title(title)
    if bars is None:
        return world
    _durations(bars, traces, geometry["max_duration"], styles, duration_legend)
    return world.figure


def _world(world: Axes, task: Mapping, traces: Mapping, geometry: dict, styles: Mapping, annotate: bool) -> None:
    """The discs, the start, and each trace's path through its control steps."""
    circle = pyplot().Circle
    world.add_patch(circle(task["obstacle"], geometry["obstacle_radius"], color="k", alpha=0.8, label="obstacle"))
    world.add_patch(circle(task["goal"], geometry["goal_radius"], color="gold", alpha=0.9, label="goal"))
    world.plot(*task["start"], "s", color="gray", ms=6, label="start")
    for label, trace in traces.items():
        path = np.array([trace["start"]] + list(trace["positions"]), np.float64).reshape(-1, 2)
        steps = len(trace["durations"])
        name = f"{label}: {steps} steps" if label is not None else f"{steps} control steps"
        world.plot(path[:, 0], path[:, 1], "-o", ms=3.5, lw=1.4, **({"label": name} | dict(styles.get(label, {}))))
        if annotate:
            for end, duration in zip(path[1:], trace["durations"]):
                world.annotate(f"{duration:.2f} s", end, xytext=(4, 4), textcoords="offset points", fontsize=7)
    half = geometry["world_half_size"]
    world.set_xlim(-half, half)
    world.set_ylim(-half, half)
    world.set_aspect("equal")
    world.set_xlabel("x (m)")
    world.set_ylabel("y (m)")
    world.legend(fontsize=6.5, loc="best")


def _durations(bars: Axes, traces: Mapping, max_duration: float, styles: Mapping, legend: bool) -> None:
    """Each control step's duration as a bar, one group per step."""
    width = 0.8 / len(traces)
    for j, (label, trace) in enumerate(traces.items()):
        durations = np.asarray(trace["durations"], np.float64)
        offsets = np.arange(1, durations.size + 1) + (j - (len(traces) - 1) / 2) * width
        bars.bar(offsets, durations, width=width, **({"label": label} | dict(styles.get(label, {}))))
    bars.xaxis.set_major_locator(pyplot().MaxNLocator(integer=True))  # steps are counted, not measured
    bars.set_xlabel("control step")
    bars.set_ylabel("duration of the step (s)")
    bars.set_ylim(0, 1.05 * max_duration)
    bars.grid(alpha=0.3, axis="y")
    if legend and None not in traces:
        bars.legend(fontsize=7)


def episodes(
    per_task: Sequence[Mapping],
    *,
    params: EnvParams | Mapping | None = None,
    styles: Mapping[str, Mapping] | None = None,
    suptitle: str | None = None,
) -> Figure:
    """``episode`` for several tasks side by side, a column each (titled "task 1", ...; one durations legend)."""
    if not per_task:
        raise ValueError("episodes() needs at least one task")
    n = len(per_task)
    fig, axes = pyplot().subplots(2, n, figsize=(3.4 * n, 6.4), gridspec_kw={"height_ratios": [3, 2]})
    axes = np.asarray(axes).reshape(2, n)
    for i, task in enumerate(per_task):
        episode(task, (axes[0, i], axes[1, i]), params=params, styles=styles, title=f"task {i + 1}",
                duration_legend=i == 0)
    if suptitle:
        fig.suptitle(suptitle)
    return fig

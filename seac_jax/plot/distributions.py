"""Control steps per task for several algorithms: a box plot with every task as a point (the paper's Figure 5)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from seac_jax.plot.canvas import axes_or_new

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def control_steps(
    per_task: Mapping[str, Any],
    ax: Axes | None = None,
    *,
    colors: Mapping[str, str] | None = None,
    shown_max: float = 30,
    title: str | None = None,
    seed: int = 0,
) -> Axes:
    """Control steps per task by algorithm: a box (quartiles, median thick) and the jittered tasks.

    Args:
      per_task: label -> control steps of each task (any shape: several seeds' tasks are
        pooled).
      ax: Axes to draw into; a new figure otherwise.
      colors: label -> colour of its points (default: matplotlib's cycle).
      shown_max: tasks with more steps (time-outs: 500) are counted under the box, not drawn.
      title: the title (default: what the marks are).
      seed: of the jitter, so a figure is drawn the same way twice.

    Returns:
      The Axes; under each box, the median and mean over all its tasks.
    """
    if ax is None:
        ax = axes_or_new(None, (8, 4.5))
        ax.figure.subplots_adjust(bottom=0.2)  # room for the notes under the boxes
    colors = colors or {}
    rng = np.random.default_rng(seed)
    for k, (label, steps) in enumerate(per_task.items()):
        steps = np.asarray(steps, np.float64).ravel()
        if not steps.size:
            raise ValueError(f"{label}: no control steps to draw (an empty array)")
        shown = steps[steps <= shown_max]
        hidden = int((steps > shown_max).sum())
        ax.boxplot(shown, positions=[k], widths=0.5, showfliers=False, medianprops={"color": "k", "lw": 2})
        # Steps are whole numbers: jitter in y too, so tasks with the same count stay apart.
        ax.scatter(k + rng.uniform(-0.18, 0.18, shown.size), shown + rng.uniform(-0.12, 0.12, shown.size),
                   s=9, alpha=0.45, color=colors.get(label, f"C{k % 10}"))
        note = (f"\n{hidden} task{'s' if hidden > 1 else ''} > {shown_max:g} not drawn (max {steps.max():.0f})"
                if hidden else "")
        ax.text(k, -0.08, f"median {np.median(steps):.0f}, mean {steps.mean():.2f}" + note,
                ha="center", va="top", fontsize=8, transform=ax.get_xaxis_transform())
    ax.set_xticks(range(len(per_task)), list(per_task))
    ax.set_ylabel("control steps per task (= energy, paper's count)")
    ax.set_title(title or "Control steps per task (box: quartiles, thick line: median; jittered points: tasks)")
    ax.grid(alpha=0.3, axis="y")
    ax.set_ylim(0, None)
    return ax

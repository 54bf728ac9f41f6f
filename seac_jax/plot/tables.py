"""A table of text drawn as a figure (the report's results table)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from seac_jax.plot.canvas import axes_or_new

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def table(
    cells: Sequence[Sequence[str]],
    row_labels: Sequence[str],
    col_labels: Sequence[str],
    ax: Axes | None = None,
    *,
    title: str | None = None,
    font_size: float = 9,
) -> Axes:
    """Text cells under column labels beside row labels, on an Axes with no frame; returns the Axes."""
    if len(cells) != len(row_labels):
        raise ValueError(f"{len(cells)} rows of cells but {len(row_labels)} row labels")
    for label, row in zip(row_labels, cells):
        if len(row) != len(col_labels):
            raise ValueError(f"row {label!r} has {len(row)} cells but there are {len(col_labels)} column labels")
    ax = axes_or_new(ax, (11, 3.6))
    ax.axis("off")
    drawn = ax.table(cellText=[list(row) for row in cells], rowLabels=list(row_labels), colLabels=list(col_labels),
                     loc="center", cellLoc="center")
    drawn.auto_set_font_size(False)
    drawn.set_fontsize(font_size)
    drawn.scale(1, 1.5)  # room above and below each line of text
    if title:
        ax.set_title(title, pad=12)
    return ax

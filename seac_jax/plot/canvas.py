"""Getting pyplot (an optional dependency), the axes to draw into, and saving a figure."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

INSTALL_HINT = 'pip install -e ".[report]"'


def pyplot():
    """``matplotlib.pyplot``, or an ImportError that says how to install it."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as err:
        raise ImportError(f"seac_jax.plot draws with matplotlib, which is not installed: {INSTALL_HINT}") from err
    return plt


def axes_or_new(ax: Axes | None, figsize: tuple[float, float]) -> Axes:
    """``ax`` itself, or the Axes of a new figure of ``figsize`` inches."""
    if ax is not None:
        return ax
    _, ax = pyplot().subplots(figsize=figsize)
    return ax


def save(fig: Figure, path: str | os.PathLike, *, dpi: int = 110, tight_bbox: bool = False) -> str:
    """Lay the figure out tightly, write it to ``path`` and close it; returns the path.

    Closing frees the figure in scripts that draw many; in a notebook, show it first. The
    backend is the caller's choice: a script with no display calls ``matplotlib.use("Agg")``.
    """
    fig.tight_layout()
    fig.savefig(path, dpi=dpi, bbox_inches="tight" if tight_bbox else None)
    pyplot().close(fig)
    return os.fspath(path)

"""The notebooks run top to bottom (on their small budget: SEAC_JAX_NOTEBOOK_SMALL=1, the same
code with smaller numbers) without an error, and every figure they promise is drawn and not blank."""

from __future__ import annotations

import base64
import io
import os
import pathlib

import numpy as np
import pytest

NOTEBOOKS = pathlib.Path(__file__).resolve().parent.parent / "notebooks"
# Figures each notebook draws: its plots are its point.
FIGURES = {"quickstart.ipynb": 3, "elastic_time.ipynb": 4}

pytestmark = pytest.mark.slow  # each compiles and trains two small agents (~1-2 min)


def test_every_notebook_is_tested():
    assert sorted(p.name for p in NOTEBOOKS.glob("*.ipynb")) == sorted(FIGURES)


def _not_blank(png: bytes) -> bool:
    """More than 2% of the pixels differ from the background, in more than a few colours."""
    from matplotlib import image

    pixels = image.imread(io.BytesIO(png), format="png")[..., :3]
    background = pixels[0, 0]
    drawn = np.any(np.abs(pixels - background) > 0.05, axis=-1).mean()
    colours = len(np.unique((pixels * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    return drawn > 0.02 and colours > 8


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_notebook_runs_and_draws_its_figures(name, tmp_path, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("SEAC_JAX_NOTEBOOK_SMALL", "1")
    book = nbformat.read(NOTEBOOKS / name, as_version=4)
    NotebookClient(book, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [out for cell in book.cells if cell.cell_type == "code" for out in cell.outputs]
    assert not [out for out in outputs if out.output_type == "error"]
    images = [base64.b64decode(out.data["image/png"]) for out in outputs if "image/png" in out.get("data", {})]
    assert len(images) >= FIGURES[name]
    assert all(_not_blank(png) for png in images)
    # Short cells: a notebook is documentation that runs.
    assert max(len(cell.source.splitlines()) for cell in book.cells if cell.cell_type == "code") <= 25

"""Writing benchmark results: one JSON file per benchmark, with what machine made it."""

from __future__ import annotations

import json
import os
import platform

import jax


def machine_info() -> dict:
    """The software and hardware a result was measured on."""
    return dict(
        jax_version=jax.__version__,
        devices=[str(d) for d in jax.devices()],
        cpu_count=os.cpu_count(),
        machine=platform.machine(),
    )


def write_result(path: str, result: dict) -> dict:
    """Write ``result`` plus machine_info() as indented JSON at ``path``; returns what was written."""
    full = {**result, **machine_info()}
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w") as f:
        json.dump(full, f, indent=2)
    print(f"wrote {path}")
    return full

"""Writing and reading benchmark results: one JSON file per benchmark, with what machine and code made it."""

from __future__ import annotations

import json
import os
import platform
import subprocess

import jax


def machine_info() -> dict:
    """The software and hardware a result was measured on."""
    return dict(
        jax_version=jax.__version__,
        devices=[str(d) for d in jax.devices()],
        cpu_count=os.cpu_count(),
        machine=platform.machine(),
    )


def code_version() -> dict:
    """The commit the repository is at and whether its tracked files had changes (None for
    each outside a git checkout), so a result names the code that made it."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True, timeout=30)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip()

    commit = git("rev-parse", "HEAD")
    changes = git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"commit": commit, "changed": None if changes is None else bool(changes)}


def commit_label(code: dict | None) -> str | None:
    """A result's commit as text: its short hash, "with changes" if its files had some (None outside git)."""
    if not code or not code.get("commit"):
        return None
    return code["commit"][:7] + (" with changes" if code.get("changed") else "")


def write_result(path: str, result: dict, code: dict | None = None) -> dict:
    """Write ``result`` plus machine_info() and the code's version (``code``, taken when the
    benchmark started; code_version() now if None) as indented JSON at ``path``; returns what was written."""
    full = {**result, **machine_info(), "code": code if code is not None else code_version()}
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w") as f:
        json.dump(full, f, indent=2)
    print(f"wrote {path}")
    return full


def read_result(path: str) -> dict:
    """A benchmark's JSON result (a race's, a claims run's) from its file, with where it came from (``source``)."""
    with open(path) as f:
        return json.load(f) | {"source": os.path.relpath(path)}

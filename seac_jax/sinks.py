"""Where the training loop's log lines go: metrics.jsonl, a progress bar, a callback.

A sink is opened once with the lines logged so far (a resumed run's history), then gets
every new line, then is closed. Lines of a several-seed run hold one value per seed.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Protocol

import numpy as np


class Sink(Protocol):
    """Receives the training loop's log lines."""

    def open(self, history: list[dict]) -> None:
        """Start, with the lines a resumed run logged before."""

    def write(self, line: dict) -> None:
        """One new log line (after every evaluation)."""

    def close(self) -> None:
        """The run ended (normally or not)."""


class MetricsFile:
    """metrics.jsonl: one JSON line per evaluation, rewritten from the history on resume
    (so lines a killed run logged after its last checkpoint are dropped)."""

    def __init__(self, path: str):
        self.path = path
        self._file = None

    def open(self, history: list[dict]) -> None:
        """Rewrite the file with the history."""
        self._file = open(self.path, "w")
        for line in history:
            self._file.write(json.dumps(line) + "\n")
        self._file.flush()

    def write(self, line: dict) -> None:
        """Append a line and flush it."""
        self._file.write(json.dumps(line) + "\n")
        self._file.flush()

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None


class ProgressBar:
    """A tqdm bar over env steps with the latest evaluation (the seeds' mean)."""

    def __init__(self, total_steps: int):
        self.total_steps = total_steps
        self._bar = None

    def open(self, history: list[dict]) -> None:
        """Show the bar at the history's last env step."""
        from tqdm import tqdm

        self._bar = tqdm(total=self.total_steps, unit="step", unit_scale=True, dynamic_ncols=True)
        self._bar.n = min(history[-1]["env_steps"], self.total_steps) if history else 0

    def write(self, line: dict) -> None:
        """Move the bar and show the evaluation."""
        evaluation = line["eval"]
        mean = lambda name: float(np.mean(evaluation[name]))  # noqa: E731
        self._bar.n = min(line["env_steps"], self.total_steps)
        self._bar.set_postfix(
            upd_s=f"{line['updates_per_s']:.0f}",
            success=f"{mean('success_rate'):.3f}",
            steps=f"{mean('median_control_steps'):.0f}",
            task_s=f"{mean('mean_task_time'):.2f}",
        )
        self._bar.refresh()

    def close(self) -> None:
        """Close the bar."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class Callback:
    """Calls a function with every new line."""

    def __init__(self, fn: Callable[[dict], None]):
        self.fn = fn

    def open(self, history: list[dict]) -> None:
        """Nothing to do."""

    def write(self, line: dict) -> None:
        """Call the function."""
        self.fn(line)

    def close(self) -> None:
        """Nothing to do."""

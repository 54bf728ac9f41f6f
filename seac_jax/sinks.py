"""Where the training loop's log lines go: metrics.jsonl, a progress bar, TensorBoard, a callback.

A sink is opened once with the lines logged so far (a resumed run's history), then gets
every new line, then is closed. Lines of a run of several members (seeds x sweep
settings) hold one value per member.
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Callable
from typing import Protocol

import numpy as np

from seac_jax.members import Members


class Sink(Protocol):
    """Receives the training loop's log lines."""

    def open(self, history: list[dict]) -> None:
        """Start, with the lines a resumed run logged before."""

    def write(self, line: dict) -> None:
        """One new log line (after every evaluation)."""

    def close(self) -> None:
        """The run ended (normally or not)."""


class MetricsFile:
    """metrics.jsonl: one JSON line per evaluation (per member and evaluation for a run of
    several members, each line with its member index, seed and setting), rewritten from the
    history on resume (so lines a killed run logged after its last checkpoint are dropped)."""

    def __init__(self, path: str, members: Members | None = None):
        self.path = path
        self.members = members
        self._file = None
        self._failed = False

    def open(self, history: list[dict]) -> None:
        """Rewrite the file with the history."""
        self._file = open(self.path, "w")
        for line in history:
            self._put(line)
        self._file.flush()

    def _put(self, line: dict) -> None:
        for row in [line] if self.members is None else self.members.split(line):
            self._file.write(json.dumps(row) + "\n")

    def write(self, line: dict) -> None:
        """Append the line(s) and flush. A line that cannot be written (no space) is warned
        about once and training goes on: every line is also in the checkpoints' history,
        from which a resume rewrites the file."""
        try:
            self._put(line)
            self._file.flush()
        except OSError as err:
            if not self._failed:
                print(f"warning: could not write {self.path} ({err.strerror or err}); training goes on, and "
                      "--resume rewrites the file from the last checkpoint", file=sys.stderr)
            self._failed = True

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            with contextlib.suppress(OSError):  # what could not be flushed was warned about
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


class TensorBoard:
    """TensorBoard event files (tensorboardX) of every number of every line, at its env step:
    ``train/<name>`` for the interval's losses and rates, ``eval/<name>`` for the evaluation;
    one directory per member (``<log_dir>/<member name>``) for a run of several. On resume
    the events after the restored history are purged, so the curves hold no duplicates."""

    def __init__(self, log_dir: str, members: Members | None = None):
        self.log_dir = log_dir
        self.members = members
        self._writers = []

    def open(self, history: list[dict]) -> None:
        """Open one writer per member; write the history where no events exist yet."""
        try:
            from tensorboardX import SummaryWriter
        except ImportError:
            raise ImportError('TensorBoard logging needs tensorboardX: pip install -e ".[tensorboard]"') from None
        import os

        names = [""] if self.members is None else self.members.names()
        fresh = not os.path.isdir(self.log_dir) or not any(files for _, _, files in os.walk(self.log_dir))
        purge = None if fresh or not history else history[-1]["env_steps"] + 1
        self._writers = [SummaryWriter(os.path.join(self.log_dir, name), purge_step=purge) for name in names]
        if fresh:
            for line in history:
                self._put(line)

    def _put(self, line: dict) -> None:
        rows = [line] if self.members is None else self.members.split(line)
        for writer, row in zip(self._writers, rows, strict=True):
            step = int(row["env_steps"])
            labels = {"env_steps", "member", "seed", *(self.members.fields if self.members else ())}
            for key, value in row.items():
                if key == "eval":
                    for name, v in value.items():
                        writer.add_scalar(f"eval/{name}", float(v), step)
                elif isinstance(value, (int, float)) and not isinstance(value, bool) and key not in labels:
                    writer.add_scalar(f"train/{key}", float(value), step)

    def write(self, line: dict) -> None:
        """Add the line's numbers and flush."""
        self._put(line)
        for writer in self._writers:
            writer.flush()

    def close(self) -> None:
        """Close the writers."""
        for writer in self._writers:
            writer.close()
        self._writers = []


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

"""A long benchmark's finished stages, kept in ``OUT/partial.json`` so that a killed run goes
on from them (``--resume``) instead of training everything again."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence


def _path(out_dir: str) -> str:
    """Where a run in ``out_dir`` keeps its finished stages."""
    return os.path.join(out_dir, "partial.json")


class PartialRun:
    """The stages a benchmark run has finished, saved after each one (atomically)."""

    def __init__(self, out_dir: str, settings: dict, same: Sequence[str], resume: bool,
                 say: Callable[[str], None] = print):
        self.path = _path(out_dir)
        self.started = time.perf_counter()
        self.earlier = self._load(settings, same) if resume else None
        self.elapsed_before = self.earlier.get("elapsed_s", 0.0) if self.earlier else 0.0
        if self.earlier is not None:
            say(f"resuming {self.path}: done up to {self.earlier['done']} ({self.elapsed_before:.0f} s spent before)")

    def _load(self, settings: dict, same: Sequence[str]) -> dict | None:
        """The killed run's data, if there is one and its ``same`` settings match these;
        SystemExit naming each changed setting otherwise (the file is left as it is)."""
        if not os.path.exists(self.path):
            return None
        with open(self.path) as f:
            data = json.load(f)
        self.check_same(data["settings"], settings, same, self.path)
        return data

    @staticmethod
    def check_same(saved: dict, settings: dict, same: Sequence[str], path: str) -> None:
        """SystemExit naming each of the ``same`` settings that differ from those saved in ``path``."""
        changed = [f"{k}: {saved.get(k)!r} -> {settings[k]!r}" for k in same if saved.get(k) != settings[k]]
        if changed:
            raise SystemExit(f"error: cannot go on from {path}: settings changed ({'; '.join(changed)}); "
                             "use the same flags or another --out")

    @staticmethod
    def exists(out_dir: str) -> bool:
        """Whether a killed run left a partial file in ``out_dir``."""
        return os.path.exists(_path(out_dir))

    @staticmethod
    def kept(out_dir: str) -> dict | None:
        """What a killed run saved in ``out_dir`` (None if it left no partial file)."""
        path = _path(out_dir)
        if not os.path.exists(path):
            return None
        with open(path) as f:
            return json.load(f)

    @staticmethod
    def kept_settings(out_dir: str) -> dict | None:
        """The settings a killed run saved in ``out_dir`` (None if it left no partial file)."""
        kept = PartialRun.kept(out_dir)
        return None if kept is None else kept["settings"]

    def restored(self, key: str, default=None):
        """What the killed run had kept under ``key`` (``default`` if nothing, or not resuming)."""
        return default if self.earlier is None else self.earlier.get(key, default)

    def elapsed(self) -> float:
        """Seconds spent on this run, those of the killed run it resumed included."""
        return self.elapsed_before + time.perf_counter() - self.started

    def keep(self, data: dict, stage: str) -> None:
        """Save ``data`` as done up to ``stage``; a kill during the write keeps the previous file."""
        tmp = self.path + ".tmp"
        with open(tmp, "w") as f:
            json.dump({**data, "done": stage, "elapsed_s": self.elapsed()}, f)
        os.replace(tmp, self.path)

    def finish(self) -> None:
        """The run is complete: its partial file goes."""
        if os.path.exists(self.path):
            os.remove(self.path)

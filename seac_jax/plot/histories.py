"""Reading a run's history, in any of the forms it is kept in, as one point per evaluation.

A history is the training loop's log lines (``loop.train``'s second result: an ``eval``
dict beside ``env_steps`` and ``wall_time``, numbers or per-member lists), the same lines
read back from metrics.jsonl (a run of several members writes one row per member and
evaluation, with its ``member``, ``seed`` and setting), or the report's curve points (the
evaluation's keys beside ``env_steps`` and ``wall_time``, no ``eval``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from typing import Any

from seac_jax.plot.labels import setting_label
from seac_jax.run_dir import MEMBERS_FILE, METRICS_FILE

# Keys of a log line that say where it was taken or by whom, not what was measured.
POSITION_KEYS = ("env_steps", "updates", "wall_time")
MEMBER_KEYS = ("member", "seed")


def _rows(history: Any) -> list[dict]:
    """The log lines of a history given as lines, a report.json run or a path."""
    if isinstance(history, (str, os.PathLike)):
        path = os.path.join(history, METRICS_FILE) if os.path.isdir(history) else os.fspath(history)
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]
    if isinstance(history, Mapping) and "curve" in history:
        history = history["curve"]
    if isinstance(history, Mapping) or not isinstance(history, Sequence):
        raise TypeError(f"a history is a list of log lines (dicts) or a path, got {type(history).__name__}")
    return list(history)


def _merge_members(points: list[dict]) -> list[dict]:
    """Per-member rows of one evaluation (same env_steps) as one point of per-member lists."""
    if not points or "member" not in points[0]:
        return points
    evaluations: dict[Any, list[dict]] = {}
    for row in points:
        evaluations.setdefault(row["env_steps"], []).append(row)
    merged = []
    for rows in evaluations.values():
        rows = sorted(rows, key=lambda row: row["member"])
        seeds = [row.get("seed") for row in rows]
        if len(set(seeds)) < len(seeds):
            raise ValueError(f"the history holds several settings ({len(rows)} members, {len(set(seeds))} seeds): "
                             "draw one curve per setting with seac_jax.plot.split_settings(history, fields)")
        merged.append({key: rows[0][key] if key in POSITION_KEYS else [row.get(key) for row in rows]
                       for key in rows[0] if key != "member"})
    return merged


def flat_points(history: Any) -> list[dict]:
    """One flat dict per evaluation of a history: numbers, or per-seed lists of them."""
    points = [{k: v for k, v in row.items() if k != "eval"} | dict(row.get("eval", {})) for row in _rows(history)]
    return _merge_members(points)


def split_settings(history: Any, fields: Sequence[str] | None = None, members: Any = None) -> dict[str, list[dict]]:
    """A sweep's history as setting label (``"alpha_energy=0.25"``) -> the history of that setting's seeds.

    Args:
      history: metrics.jsonl rows (a list, a file or a run dir), or the training loop's
        lines of per-member lists together with ``members``.
      fields: the swept fields; default: ``members.fields``, or a run dir's members.json.
      members: the run's ``seac_jax.members.Members`` (its ``split`` gives each member's row).

    Returns:
      Label -> member rows, in the order of the settings; ready for ``learning_curves``.
    """
    if fields is None and members is not None:
        fields = members.fields
    if fields is None and isinstance(history, (str, os.PathLike)):
        run_dir = history if os.path.isdir(history) else os.path.dirname(os.fspath(history))
        path = os.path.join(run_dir, MEMBERS_FILE)
        if os.path.exists(path):
            with open(path) as f:
                fields = list(json.load(f)["sweep"])
    if not fields:
        raise ValueError("split_settings needs the swept fields: fields=..., members=..., "
                         "or a run dir with members.json")
    rows = _rows(history)
    if rows and "member" not in rows[0]:
        if members is None:
            raise ValueError("these lines hold per-member lists and no member labels: pass members=the run's Members")
        rows = [row for line in rows for row in members.split(line)]
    settings: dict[str, list[dict]] = {}
    for row in rows:
        missing = [name for name in fields if name not in row]
        if missing:
            raise ValueError(f"a row lacks the swept field(s) {', '.join(missing)}; it has {', '.join(row)}")
        settings.setdefault(setting_label(fields, [row[name] for name in fields]), []).append(row)
    return settings

"""An experiment: train a config for several seeds and sweep settings in one program,
evaluate every member on the same fresh tasks, and tabulate the results (one row per
seed x setting), from Python (``run``) or the CLI (``python -m seac_jax.train --seeds 4``).

    from seac_jax.configs import default_preset
    from seac_jax.experiment import run
    ex = run(default_preset("seac", total_steps=500_000), seeds=[0, 1], sweep={"alpha_energy": [0.25, 1, 4]})
    ex.table          # list of dicts: seed, alpha_energy, success_rate, mean_control_steps, ...
    ex.state(3)       # member 3's train state (seed 1, alpha_energy 1)
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import time
from collections.abc import Sequence
from typing import Any

import jax

from seac_jax.atomic_file import RunFileWriteError, write_bytes
from seac_jax.configs import Config
from seac_jax.learning_curve import first_reaching
from seac_jax.loop import FINAL_EVAL_EPISODES, final_evaluation, train
from seac_jax.members import Members, Sweep
from seac_jax.rollout import EvalMetrics
from seac_jax.run_dir import POLICIES_DIR, RESULTS_FILE


@dataclasses.dataclass
class Experiment:
    """What a run of several members leaves (one member is a run of one seed)."""

    config: Config
    members: Members | None
    """The seeds and settings (None: a plain run of config.seed)."""
    states: Any
    """Train states, with a leading member axis when ``members`` is given."""
    history: list[dict]
    """The training loop's log lines (per-member lists with members)."""
    table: list[dict]
    """One row per member: seed, swept values, the final evaluation, time to 95% / 99%."""
    outcomes: EvalMetrics
    """Per-task results of the final evaluation (NumPy; a leading member axis with members)."""

    def state(self, i: int = 0):
        """The train state of member ``i``."""
        return member_state(self.states, self.members, i)

    def member_config(self, i: int = 0) -> Config:
        """The config member ``i`` was trained with (its seed and setting in place)."""
        return member_config(self.config, self.members, i)

    def curve(self, i: int = 0) -> list[dict]:
        """Member ``i``'s evaluations: env_steps, wall_time and the evaluation summary."""
        lines = member_lines(self.history, self.members)[i]
        return [{"env_steps": ln["env_steps"], "wall_time": ln["wall_time"], **ln["eval"]} for ln in lines]


def member_state(states, members: Members | None, i: int):
    """Member ``i``'s train state out of the stacked ones (a plain run's is the state itself)."""
    return states if members is None else jax.tree.map(lambda x: x[i], states)


def member_config(config: Config, members: Members | None, i: int) -> Config:
    """The config member ``i`` trains with (a plain run's is ``config``)."""
    return config if members is None else members.config(config, i)


def member_lines(history: list[dict], members: Members | None) -> list[list[dict]]:
    """Each member's log lines (every line split once; a plain run is one member)."""
    if members is None:
        return [history]
    rows = [members.split(line) for line in history]
    return [[row[i] for row in rows] for i in range(len(members))]


def results_table(config: Config, members: Members | None, history: list[dict], final: dict,
                  extra_wall_s: float = 0.0) -> list[dict]:
    """One row per member: its seed and setting, the final evaluation and when it reached 95% / 99%."""
    labels = [{"seed": config.seed}] if members is None else members.labels()
    rows = []
    for i, (label, lines) in enumerate(zip(labels, member_lines(history, members), strict=True)):
        row = dict(label)
        row.update({k: (v if members is None else v[i]) for k, v in final.items()})
        curve = [ln["eval"] | {"wall_time": ln["wall_time"]} for ln in lines]
        row.update(
            time_to_95=first_reaching(curve, 0.95),
            time_to_99=first_reaching(curve, 0.99),
            # Training (summed over resumed sessions, to its last evaluation) plus the final evaluation.
            wall_time=(history[-1]["wall_time"] if history else 0.0) + extra_wall_s,
            env_steps=history[-1]["env_steps"] if history else 0,
            updates=history[-1]["updates"] if history else 0,
        )
        rows.append(row)
    return rows


def run(
    config: Config,
    seeds: Sequence[int] | None = None,
    sweep: Sweep | None = None,
    episodes: int = FINAL_EVAL_EPISODES,
    **train_kwargs,
) -> Experiment:
    """Train every seed x setting in one program (``loop.train``'s keywords apply), evaluate
    each on ``episodes`` fresh tasks and tabulate; with neither seeds nor sweep, one run."""
    several = seeds is not None or bool(sweep)
    members = Members.of(config, seeds, sweep) if several else None
    states, history = train(config, seeds=seeds, sweep=sweep, **train_kwargs)
    return evaluated(config, members, states, history, episodes, devices=train_kwargs.get("devices", 1))


def evaluated(config: Config, members: Members | None, states, history: list[dict],
              episodes: int = FINAL_EVAL_EPISODES, devices: int = 1) -> Experiment:
    """The experiment of trained ``states``: every member evaluated on ``episodes`` fresh tasks, tabulated."""
    t0 = time.perf_counter()
    final, per_task = final_evaluation(config, states, episodes, members, per_task=True, devices=devices)
    table = results_table(config, members, history, final, time.perf_counter() - t0)
    return Experiment(config, members, states, history, table, per_task)


def write_policies(run_dir: str, config: Config, members: Members | None, states) -> list[str]:
    """Export the policy (several members: ``policies/<member>.npz``); the names written.
    Raises ``RunFileWriteError`` (nothing partial is left)."""
    from seac_jax.algos import make_env
    from seac_jax.policy import export

    if members is None:
        export(states, os.path.join(run_dir, "policy.npz"), make_env(config).params)
        return ["policy.npz"]
    os.makedirs(os.path.join(run_dir, POLICIES_DIR), exist_ok=True)
    for i, name in enumerate(members.names()):
        export(member_state(states, members, i), os.path.join(run_dir, POLICIES_DIR, f"{name}.npz"),
               make_env(member_config(config, members, i)).params)
    return [f"{POLICIES_DIR}/"]


def write_results(run_dir: str, ex: Experiment, policies: bool = True) -> tuple[list[str], list[str]]:
    """The policies first (they are small, and what a run is for; ``policies=False``: they
    were written already), then final_eval.json and (several members) results.csv, each
    whole or not at all; the names written and one line per file that could not be (path,
    bytes needed, bytes free)."""
    written, failed = [], []

    def attempt(write) -> None:
        try:
            written.extend(write())
        except RunFileWriteError as err:
            failed.append(str(err))

    if policies:
        attempt(lambda: write_policies(run_dir, ex.config, ex.members, ex.states))
    final = {k: v for k, v in ex.table[0].items() if k != "seed"} if ex.members is None else {"members": ex.table}
    attempt(lambda: _write(os.path.join(run_dir, "final_eval.json"), json.dumps(final, indent=2)))
    if ex.members is not None:
        table = io.StringIO(newline="")
        writer = csv.DictWriter(table, fieldnames=list(ex.table[0]))
        writer.writeheader()
        writer.writerows(ex.table)
        attempt(lambda: _write(os.path.join(run_dir, RESULTS_FILE), table.getvalue()))
    return written, failed


def _write(path: str, text: str) -> list[str]:
    write_bytes(path, text.encode())
    return [os.path.basename(path)]


def format_table(table: list[dict], columns: Sequence[str] | None = None) -> str:
    """The results as aligned text, one line per member."""
    columns = list(columns or [c for c in table[0] if c not in ("episodes", "updates", "env_steps", "time_to_99")])
    cells = [[_cell(row.get(c)) for c in columns] for row in table]
    widths = [max(len(c), *(len(r[j]) for r in cells)) for j, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths, strict=True)) for r in cells]
    return "\n".join(lines)


def _cell(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)

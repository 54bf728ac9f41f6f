"""Axis labels, with units, for the quantities the plots draw."""

from __future__ import annotations

from collections.abc import Sequence
from numbers import Number
from typing import Any

# The keys of seac_jax.rollout.summarize and of a metrics.jsonl line. Rates are fractions
# of the evaluation's tasks; control steps are per task (one unit of energy each, the
# paper's count).
LABELS = {
    "success_rate": "success rate (fraction of tasks)",
    "crash_rate": "crash rate (fraction of tasks)",
    "timeout_rate": "time-out rate (fraction of tasks)",
    "mean_return": "average return",
    "mean_control_steps": "average control steps per task",
    "median_control_steps": "median control steps per task",
    "p90_control_steps": "90th percentile of control steps per task",
    "mean_task_time": "average task time (s)",
    "energy_per_task": "average energy per task (J)",
    "solved_control_steps": "average control steps per solved task",
    "solved_task_time": "average time per solved task (s)",
    "episodes": "evaluation episodes",
    "env_steps": "env steps (per seed)",
    "updates": "gradient updates (per seed)",
    "wall_time": "wall-clock time (s, compilation included)",
    "env_steps_per_s": "env steps per second",
    "updates_per_s": "gradient updates per second",
    "alpha_energy": "alpha_energy (weight of the energy cost)",
    "alpha_time": "alpha_time (weight of the time cost)",
    "alpha_task": "alpha_task (weight of the task reward)",
}


def axis_label(name: str) -> str:
    """The label of ``name`` with its unit, or the name itself if it is not known."""
    return LABELS.get(name, name)


def setting_label(names: Sequence[str], values: Sequence[Any]) -> str:
    """A sweep setting as text: ``"alpha_energy=0.5, alpha_time=1"``."""
    def text(value: Any) -> str:
        return f"{value:g}" if isinstance(value, Number) and not isinstance(value, bool) else str(value)

    return ", ".join(f"{name}={text(value)}" for name, value in zip(names, values, strict=True))

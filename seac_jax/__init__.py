"""seac_jax: RL controllers that choose their own control rate, in pure JAX."""

from seac_jax.env import (
    EnvParams,
    EnvState,
    PointMassEnv,
    StepOutcome,
    auto_reset_batch,
    auto_reset_step,
    observe,
    sample_task,
    simulate_action,
    simulate_step,
    simulate_step_batch,
)

__all__ = [
    "EnvParams",
    "EnvState",
    "PointMassEnv",
    "StepOutcome",
    "auto_reset_batch",
    "auto_reset_step",
    "observe",
    "sample_task",
    "simulate_action",
    "simulate_step",
    "simulate_step_batch",
]

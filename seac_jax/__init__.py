"""seac_jax: RL controllers that choose their own control rate, in pure JAX.

The curated API: the env and its physics, configs and presets, the algorithm registry and
builders, the step plan. Training with logging and checkpoints is ``seac_jax.loop.train``
(``python -m seac_jax.train`` on the command line); deployment is ``seac_jax.policy``.
"""

from seac_jax.algos import ALGOS, make_algorithm, make_env, make_train
from seac_jax.configs import PPOConfig, SACConfig, default_preset, paper_preset, preset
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
from seac_jax.plan import StepPlan, step_plan

__all__ = [
    "ALGOS",
    "EnvParams",
    "EnvState",
    "PPOConfig",
    "PointMassEnv",
    "SACConfig",
    "StepOutcome",
    "StepPlan",
    "auto_reset_batch",
    "auto_reset_step",
    "default_preset",
    "make_algorithm",
    "make_env",
    "make_train",
    "observe",
    "paper_preset",
    "preset",
    "sample_task",
    "simulate_action",
    "simulate_step",
    "simulate_step_batch",
    "step_plan",
]

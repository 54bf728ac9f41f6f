"""seac_jax: RL controllers that choose their own control rate, in pure JAX.

The curated API: the env and its physics, configs and presets, the algorithm registry and
builders, the step plan. Training with logging and checkpoints is ``seac_jax.loop.train``
(``python -m seac_jax.train`` on the command line); deployment is ``seac_jax.policy``.
"""

import os

# XLA:CPU logs an error line for every program it loads from the persistent compilation
# cache (it wrongly counts two LLVM tuning flags as missing CPU features, openxla/xla#44565).
# Hide XLA's C++ log below FATAL unless the user chose a level; it takes effect only when
# seac_jax is imported before jax (as the CLI does). Python-side errors are unaffected.
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")

from seac_jax.quiet_imports import import_mjx_quietly  # noqa: E402

import_mjx_quietly()  # before Brax is imported: a user sees only our own output

from seac_jax.algos import ALGOS, make_algorithm, make_env, make_train  # noqa: E402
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

# Gymnasium's ids (seac_jax/PointMass-v0, seac_jax/PointMass5Hz-v0), registered without
# importing gymnasium: now if it is imported, else when it first is (seac_jax.adapters).
from seac_jax.adapters import register_gymnasium_envs_on_import  # noqa: E402

register_gymnasium_envs_on_import()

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

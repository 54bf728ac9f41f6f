"""Brax's own trainers run on PointMassEnv through its Brax API (the pinned stack works)."""

from __future__ import annotations

import functools

import jax
import numpy as np
import pytest

from seac_jax.env import EnvParams, PointMassEnv

# Each test trains or benchmarks for ~40 s; CI runs them in the slow pass.
pytestmark = pytest.mark.slow


@pytest.mark.parametrize("fixed_duration", [None, 0.2])
def test_brax_ppo_trains_on_point_mass(fixed_duration):
    from brax.training.agents.ppo import train as ppo

    env = PointMassEnv(EnvParams(substeps=2), fixed_duration=fixed_duration)
    metrics = []
    train = functools.partial(
        ppo.train,
        num_timesteps=2048,
        episode_length=50,
        num_envs=16,
        batch_size=16,
        num_minibatches=2,
        unroll_length=8,
        num_updates_per_batch=1,
        num_evals=2,
        seed=0,
        progress_fn=lambda step, m: metrics.append((step, m)),
    )
    # Brax's wrappers mix int32 and float32 (EpisodeWrapper), which the suite's strict
    # promotion rejects; the relaxation is scoped to Brax's code only.
    with jax.numpy_dtype_promotion("standard"), jax.numpy_rank_promotion("allow"):
        make_policy, params, _ = train(environment=env)
    assert metrics, "brax reported no evaluation"
    assert np.isfinite(float(metrics[-1][1]["eval/episode_reward"]))
    assert make_policy(params) is not None

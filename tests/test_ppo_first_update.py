"""PPO: on the first minibatch of an iteration the policy is the one that acted, so the
probability ratio is 1: approx KL 0, nothing clipped, surrogate loss -mean(advantage)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.env_params import EnvParams
from seac_jax.configs import default_preset
from seac_jax.algos.ppo import clipped_surrogate_loss, make_ppo


def tiny(minibatches):
    return default_preset(
        "eppo", num_envs=8, unroll_length=4, epochs=1, minibatches=minibatches, total_steps=8 * 4 * 8,
        actor_widths=(8,), critic_widths=(8,), eval_episodes=8, env=EnvParams(substeps=2),
    )


def test_clipped_surrogate_at_ratio_one_is_minus_mean_advantage():
    k1, k2 = jax.random.split(jax.random.key(0))
    log_prob = jax.random.normal(k1, (64,)) * 3.0
    adv = jax.random.normal(k2, (64,)) * 2.0 + 0.5
    for eps in (0.05, 0.2, 0.5):
        loss = clipped_surrogate_loss(log_prob, log_prob, adv, eps)
        assert float(loss) == pytest.approx(-float(jnp.mean(adv)), rel=1e-6, abs=1e-6)
    # A ratio away from 1 changes it (the check above is not vacuous).
    moved = clipped_surrogate_loss(log_prob + 0.1, log_prob, adv, 0.2)
    assert abs(float(moved) + float(jnp.mean(adv))) > 1e-3


def test_first_minibatch_has_ratio_one():
    config = tiny(minibatches=1)
    ppo = make_ppo(config)
    hp = config.hyperparams()
    chunk = jax.jit(ppo.train_iterations)
    state = jax.jit(ppo.init)(jax.random.key(0), hp)
    # Two calls: the second runs with observation statistics updated by the first, so a
    # rollout and a loss that normalised with different statistics would show here.
    for _ in range(2):
        state, metrics = chunk(state, hp, 1)
        kl, clipped, pg = (np.asarray(x) for x in (metrics.approx_kl, metrics.clip_fraction, metrics.policy_loss))
        assert kl.shape == ()  # the chunk's mean over its one iteration
        np.testing.assert_allclose(kl, 0.0, atol=1e-6)
        np.testing.assert_array_equal(clipped, 0.0)
        # Ratio 1: the surrogate is -mean of the normalised advantages, which is 0.
        np.testing.assert_allclose(pg, 0.0, atol=1e-5)
    assert float(state.obs_stats.count) == 2 * config.rollout_size
    assert int(state.updates) == 2


@pytest.mark.slow  # ~15 s; CI runs it in the slow pass
def test_later_minibatches_see_a_moved_policy():
    # The same metrics are not stuck at 0: with two minibatches the second one is taken
    # after an update, so the iteration's mean KL is positive.
    config = tiny(minibatches=2)
    ppo = make_ppo(config)
    hp = config.hyperparams()
    state = jax.jit(ppo.init)(jax.random.key(0), hp)
    _, metrics = jax.jit(ppo.train_iterations)(state, hp, 1)
    assert float(metrics.approx_kl) > 1e-5

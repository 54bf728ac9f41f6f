"""PPO / elastic PPO: GAE against a loop, clipped losses by hand, statistics, runs."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.env_params import EnvParams
from seac_jax.configs import ALGO_PRESETS, default_preset
from seac_jax.normalization import normalize, stats_init, stats_update
from seac_jax.algos.ppo import clipped_surrogate_loss, gae, make_ppo, value_loss
from seac_jax.networks import pre_tanh_log_prob
from seac_jax.networks import sample_action


def gae_loop(rewards, values, next_values, discounts, terminated, done, lam):
    """Plain Python GAE over a (T, N) batch."""
    T, N = rewards.shape
    adv = np.zeros((T, N))
    for n in range(N):
        running = 0.0
        for t in reversed(range(T)):
            delta = rewards[t, n] + discounts[t, n] * (1 - terminated[t, n]) * next_values[t, n] - values[t, n]
            running = delta + discounts[t, n] * lam * (1 - done[t, n]) * running
            adv[t, n] = running
    return adv, adv + values


def test_gae_matches_python_loop_with_truncation_and_termination():
    rng = np.random.default_rng(0)
    T, N = 23, 7
    rewards = rng.normal(size=(T, N))
    values = rng.normal(size=(T, N))
    next_values = rng.normal(size=(T, N))
    discounts = rng.uniform(0.9, 0.999, size=(T, N))  # time-aware discounts differ per step
    terminated = (rng.uniform(size=(T, N)) < 0.1).astype(float)
    truncated = ((rng.uniform(size=(T, N)) < 0.1) & (terminated == 0)).astype(float)
    done = np.maximum(terminated, truncated)
    assert terminated.sum() > 0 and truncated.sum() > 0
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    adv, ret = gae(*(f32(x) for x in (rewards, values, next_values, discounts, terminated, done)), 0.9)
    adv_ref, ret_ref = gae_loop(rewards, values, next_values, discounts, terminated, done, 0.9)
    np.testing.assert_allclose(np.asarray(adv), adv_ref, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(np.asarray(ret), ret_ref, rtol=1e-4, atol=1e-4)


def test_gae_bootstraps_at_truncation_only():
    # One step that ends the episode: truncated -> r + g V(next); terminated -> r.
    one = lambda v: jnp.full((1, 1), v, jnp.float32)  # noqa: E731
    adv_trunc, _ = gae(one(1.0), one(0.0), one(5.0), one(0.9), one(0.0), one(1.0), 0.95)
    adv_term, _ = gae(one(1.0), one(0.0), one(5.0), one(0.9), one(1.0), one(1.0), 0.95)
    assert float(adv_trunc[0, 0]) == pytest.approx(1.0 + 0.9 * 5.0)
    assert float(adv_term[0, 0]) == pytest.approx(1.0)


def test_clipped_surrogate_by_hand():
    log_prob = jnp.log(jnp.array([1.5, 0.5, 1.1, 0.7]))
    old = jnp.zeros(4)
    adv = jnp.array([2.0, 1.0, -1.0, -3.0])
    # ratios 1.5, 0.5, 1.1, 0.7 with eps 0.2 -> min(rA, clip(r)A):
    # 1.5*2 vs 1.2*2 -> 2.4; 0.5*1 vs 0.8*1 -> 0.5; 1.1*-1 vs 1.1*-1 -> -1.1; 0.7*-3 vs 0.8*-3 -> -2.4
    expected = -np.mean([2.4, 0.5, -1.1, -2.4])
    assert float(clipped_surrogate_loss(log_prob, old, adv, 0.2)) == pytest.approx(expected, rel=1e-5)


def test_value_loss_by_hand():
    values, old, returns = jnp.array([1.0, 3.0]), jnp.array([0.0, 2.5]), jnp.array([2.0, 2.0])
    # Unclipped errors 1 and 1; clipped (eps 0.5) values 0.5 and 3.0 -> errors 2.25 and 1.
    assert float(value_loss(values, old, returns, jnp.inf)) == pytest.approx(0.5 * (1.0 + 1.0) / 2)
    assert float(value_loss(values, old, returns, 0.5)) == pytest.approx(0.5 * (2.25 + 1.0) / 2)


def test_pre_tanh_log_prob_matches_distrax_sample():
    mean, log_std = jnp.array([0.2, -0.7, 1.0]), jnp.array([-1.0, 0.0, 0.3])
    for seed in range(5):
        key = jax.random.key(seed)
        action, log_prob = sample_action(mean, log_std, key)
        # Recover the pre-tanh sample the same way distrax draws it.
        pre = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
        if np.allclose(np.tanh(np.asarray(pre)), np.asarray(action), atol=1e-6):
            assert float(pre_tanh_log_prob(mean, log_std, pre)) == pytest.approx(float(log_prob), rel=1e-4, abs=1e-4)
        # Always: it equals the change-of-variables formula.
        expected = float(
            jnp.sum(-0.5 * ((pre - mean) / jnp.exp(log_std)) ** 2 - log_std - 0.5 * jnp.log(2 * jnp.pi))
            - jnp.sum(jnp.log(1 - jnp.tanh(pre) ** 2))
        )
        assert float(pre_tanh_log_prob(mean, log_std, pre)) == pytest.approx(expected, rel=1e-4, abs=1e-3)


def test_observation_statistics_match_numpy():
    rng = np.random.default_rng(1)
    batches = [rng.normal(loc=3.0, scale=2.0, size=(int(rng.integers(5, 50)), 11)) for _ in range(6)]
    stats = stats_init(11)
    for b in batches:
        stats = stats_update(stats, jnp.asarray(b, jnp.float32))
    everything = np.concatenate(batches)
    np.testing.assert_allclose(np.asarray(stats.mean), everything.mean(0), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(np.asarray(stats.var), everything.var(0), rtol=1e-3, atol=1e-4)
    assert float(stats.count) == everything.shape[0]
    z = np.asarray(normalize(stats, jnp.asarray(everything, jnp.float32)))
    np.testing.assert_allclose(z.mean(0), 0.0, atol=1e-3)
    np.testing.assert_allclose(z.std(0), 1.0, atol=1e-3)


def tiny(algo="ppo", **kw):
    base = dict(num_envs=8, unroll_length=4, epochs=2, minibatches=2, total_steps=8 * 4 * 6,
                actor_widths=(16,), critic_widths=(16,), eval_every=8 * 4 * 2, eval_episodes=8, env=EnvParams(substeps=2))
    base.update(kw)
    return default_preset(algo, **base)


@pytest.mark.parametrize("algo", ["ppo", "eppo"])
def test_same_seed_same_result_and_no_recompilation(algo):
    config = tiny(algo)
    ppo = make_ppo(config)
    hp = config.hyperparams()
    assert ppo.env.action_size == (3 if algo == "eppo" else 2)
    chunk = jax.jit(ppo.train_iterations)
    runs = []
    for _ in range(2):
        state = jax.jit(ppo.init)(jax.random.key(0), hp)
        for _ in range(3):
            state, metrics = chunk(state, hp, 2)
        runs.append(state)
    assert chunk._cache_size() == 1
    for a, b in zip(jax.tree.leaves(runs[0].actor_params), jax.tree.leaves(runs[1].actor_params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert int(runs[0].updates) == 3 * 2 * config.epochs * config.minibatches
    assert int(runs[0].env_steps) == 3 * 2 * config.rollout_size
    assert float(runs[0].obs_stats.count) == 3 * 2 * config.rollout_size
    assert np.all(np.isfinite(np.asarray(metrics.policy_loss)))


def test_elastic_ppos_default_departs_from_ppos_only_where_its_own_preset_says():
    ppo, eppo = default_preset("ppo"), default_preset("eppo")
    differ = {f.name for f in dataclasses.fields(ppo) if getattr(ppo, f.name) != getattr(eppo, f.name)}
    assert differ == {"algo", *ALGO_PRESETS["default", "eppo"]}
    assert default_preset("eppo", minibatches=8).minibatches == 8  # an override still wins


def test_minibatches_must_divide_rollout():
    with pytest.raises(ValueError, match="minibatches=3"):
        tiny(minibatches=3).validate()


@pytest.mark.slow  # ~40 s; CI runs it in the slow pass
def test_vmap_over_seeds_matches_single_runs():
    from seac_jax.algos import make_train

    config = tiny("eppo")
    hp = config.hyperparams()
    single, _ = jax.jit(make_train(config))(jax.random.key(5), hp)
    keys = jnp.stack([jax.random.key(5), jax.random.key(6)])
    batched, _ = jax.jit(jax.vmap(make_train(config), in_axes=(0, None)))(keys, hp)
    for x, y in zip(jax.tree.leaves(single.actor_params), jax.tree.leaves(batched.actor_params)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y[0]), rtol=1e-4, atol=1e-5)
        assert not np.allclose(np.asarray(y[0]), np.asarray(y[1]))

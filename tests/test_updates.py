"""The pieces every update shares: schedule, discount, the non-finite guard, safe log-probs."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from seac_jax.algos.updates import all_finite, commit_if_finite, gradient_step, schedule_scale, transition_discount
from seac_jax.networks import action_log_prob, pre_tanh_log_prob


def test_schedule_starts_at_one_and_reaches_the_final_fraction_on_the_last_update():
    scale = jax.vmap(lambda u: schedule_scale(jnp.float32(0.2), u, 11))(jnp.arange(14, dtype=jnp.int32))
    np.testing.assert_allclose(np.asarray(scale), np.r_[1.0 - 0.08 * np.arange(11), [0.2] * 3], rtol=1e-6)
    assert float(schedule_scale(jnp.float32(0.2), jnp.int32(0), 1)) == 1.0  # a one-update run


def test_discount_per_step_or_per_reference_duration():
    elapsed = jnp.array([0.2, 0.4, 0.05], jnp.float32)
    fixed = transition_discount(jnp.float32(0.9), elapsed, jnp.float32(0.2), time_aware=False)
    np.testing.assert_array_equal(np.asarray(fixed), np.full(3, 0.9, np.float32))
    aware = transition_discount(jnp.float32(0.9), elapsed, jnp.float32(0.2), time_aware=True)
    np.testing.assert_allclose(np.asarray(aware), 0.9 ** np.array([1.0, 2.0, 0.25]), rtol=1e-6)


def test_guard_refuses_overflowing_parameters_behind_a_finite_loss():
    old = {"w": jnp.ones(3), "count": jnp.int32(4)}
    overflowed = {"w": jnp.array([1.0, jnp.inf, 2.0]), "count": jnp.int32(5)}
    kept, bad = commit_if_finite(overflowed, old, (jnp.float32(0.5),), jnp.int32(7), jnp.int32(-1))
    np.testing.assert_array_equal(np.asarray(kept["w"]), np.ones(3))
    assert int(kept["count"]) == 4 and int(bad) == 7
    # Once bad, even a good update is not applied and the first bad count stays.
    good = {"w": jnp.full(3, 2.0), "count": jnp.int32(6)}
    kept, bad = commit_if_finite(good, old, (jnp.float32(0.5),), jnp.int32(8), bad)
    np.testing.assert_array_equal(np.asarray(kept["w"]), np.ones(3))
    assert int(bad) == 7
    kept, bad = commit_if_finite(good, old, (jnp.float32(0.5),), jnp.int32(8), jnp.int32(-1))
    np.testing.assert_array_equal(np.asarray(kept["w"]), np.full(3, 2.0))
    assert int(bad) == -1
    _, bad = commit_if_finite(good, old, (jnp.float32(jnp.nan),), jnp.int32(9), jnp.int32(-1))
    assert int(bad) == 9
    assert not bool(all_finite({"a": jnp.zeros(2)}, jnp.array([jnp.nan])))


def test_gradient_step_runs_adam_at_the_given_rate():
    tx = optax.inject_hyperparams(optax.adam)(learning_rate=1.0)
    params = jnp.zeros(2)
    state = tx.init(params)
    grads = jnp.array([1.0, -1.0])
    new, state = gradient_step(tx, grads, state, params, jnp.float32(0.01))
    # Adam's first step moves each coordinate by the rate against the gradient's sign.
    np.testing.assert_allclose(np.asarray(new), [-0.01, 0.01], rtol=1e-4)
    assert float(state.hyperparams["learning_rate"]) == pytest.approx(0.01)


def test_log_prob_of_a_saturated_action_is_finite():
    mean, log_std = jnp.zeros(3), jnp.zeros(3)
    at_edge = action_log_prob(mean, log_std, jnp.array([1.0, -1.0, 0.0]))
    assert np.isfinite(float(at_edge))
    inside = jnp.array([0.3, -0.7, 0.1])
    np.testing.assert_allclose(
        float(action_log_prob(mean, log_std, inside)), float(pre_tanh_log_prob(mean, log_std, jnp.arctanh(inside))), rtol=1e-5
    )

"""MOSEAC's adaptive reward (``seac_jax.adaptive_reward``) against a hand-computed sequence
of returns, its trend against NumPy's least squares, and in a training run."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seac_jax.adaptive_reward import decide, energy_factor, record, slope, trend_init, weights
from seac_jax.configs import default_preset
from seac_jax.env import EnvParams
from seac_jax.loop import train
from seac_jax.programs import state_shape
from seac_jax.types import Transition


def _step(rewards, ended, truncated=None) -> Transition:
    """A vectorised step of len(rewards) envs (only the fields the rule reads matter)."""
    r = jnp.asarray(rewards, jnp.float32)
    ended = jnp.asarray(ended, jnp.float32)
    truncated = jnp.zeros_like(r) if truncated is None else jnp.asarray(truncated, jnp.float32)
    zeros = jnp.zeros_like(r)
    return Transition(zeros, zeros, r, zeros, ended * (1.0 - truncated), truncated, zeros)


def test_episode_returns_are_summed_per_env_and_their_mean_is_pushed_once_per_iteration():
    trend = trend_init(num_envs=2, window=4)
    trend = record(trend, _step([1.0, 4.0], [0, 1]))  # env 1's episode ends: return 4
    trend = record(trend, _step([2.0, 1.0], [1, 0]))  # env 0's ends: 1 + 2 = 3
    trend = record(trend, _step([7.0, 2.0], [0, 0], None))  # both running on
    assert float(trend.ended_count) == 2 and float(trend.ended_sum) == 7.0
    np.testing.assert_allclose(np.asarray(trend.episode_return), [7.0, 3.0])
    trend = decide(trend, 0.5, 3.0)
    assert int(trend.count) == 1 and float(trend.window[0]) == 3.5 and float(trend.gain) == 1.0
    assert float(trend.ended_count) == 0 and float(trend.ended_sum) == 0
    # A time-limit truncation ends an episode too.
    trend = decide(record(trend, _step([1.0, 1.0], [1, 0], truncated=[1, 0])), 0.5, 3.0)
    assert int(trend.count) == 2 and float(trend.window[1]) == 8.0


@jax.jit
def _one_iteration(trend, mean_return, ended):
    return decide(record(trend, _step(mean_return[None], ended[None])), 0.5, 1.8)


def _iteration(trend, mean_return):
    """One iteration (step 0.5, cap 1.8) whose only ended episode has ``mean_return`` (None: none ended)."""
    ended = mean_return is not None
    return _one_iteration(trend, jnp.float32(mean_return if ended else 0.0), jnp.float32(ended))


def test_the_gain_follows_a_hand_computed_sequence_of_returns():
    # Window 3, step 0.5, cap 1.8. Iteration mean returns and what the rule must do:
    #  5     one entry: no trend yet (the authors' zero-padded window [5, 0, 0] would fall)
    #  3     [5, 3]: slope -2 -> gain 1.5
    #  4     [5, 3, 4]: slope -0.5 -> 2.0, capped at 1.8
    #  None  no episode ended: nothing is pushed, the gain stays
    #  10    [3, 4, 10]: slope 3.5 -> stays 1.8
    #  1     [4, 10, 1]: slope -1.5 -> stays 1.8 (at the cap)
    expected = [(5.0, 1.0, [5.0]), (3.0, 1.5, [5.0, 3.0]), (4.0, 1.8, [5.0, 3.0, 4.0]), (None, 1.8, [5.0, 3.0, 4.0]),
                (10.0, 1.8, [3.0, 4.0, 10.0]), (1.0, 1.8, [4.0, 10.0, 1.0])]
    trend = trend_init(num_envs=1, window=3)
    for mean_return, gain, window in expected:
        trend = _iteration(trend, mean_return)
        assert float(trend.gain) == pytest.approx(gain), (mean_return, float(trend.gain))
        count, head, w = int(trend.count), int(trend.head), np.asarray(trend.window)
        assert [float(w[(head - count + k) % 3]) for k in range(count)] == window


def test_the_first_decisions_see_only_the_episodes_there_are():
    # A rising start: the zero-padded window of the authors' code reads it as falling.
    trend = trend_init(num_envs=1, window=10)
    for mean_return in (2.0, 3.0, 4.0):
        trend = _iteration(trend, mean_return)
    assert float(trend.gain) == 1.0
    padded = np.array([2.0, 3.0, 4.0] + [0.0] * 7)
    assert np.polyfit(np.arange(10), padded, 1)[0] < 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=0, max_size=25), st.integers(2, 8))
def test_the_trend_is_the_least_squares_slope_of_the_filled_entries_in_order(values, window):
    trend = trend_init(num_envs=1, window=window)
    for v in values:
        trend = _iteration(trend, v)
    newest = values[-window:]
    got = float(slope(trend.window, trend.count, trend.head))
    want = np.polyfit(np.arange(len(newest)), newest, 1)[0] if len(newest) >= 2 else 0.0
    assert got == pytest.approx(want, rel=1e-3, abs=1e-3)


def test_weights_start_at_the_configured_ones_and_trade_energy_for_task_as_the_gain_grows():
    params = EnvParams(alpha_task=2.0, alpha_energy=0.5, alpha_time=3.0)
    assert weights(params, None) is params
    trend = trend_init(1, 3)
    at_one = weights(params, trend)
    assert float(at_one.alpha_task) == 2.0 and float(at_one.alpha_energy) == 0.5 and at_one.alpha_time == 3.0
    at_two = weights(params, trend.replace(gain=jnp.float32(2.0)))
    assert float(at_two.alpha_task) == pytest.approx(4.0)
    assert float(at_two.alpha_energy) == pytest.approx(0.5 * 2 * (1 - 1 / (1 + np.exp(-1.0))), rel=1e-6)
    gains = jnp.linspace(1.0, 5.0, 9)
    assert bool(jnp.all(jnp.diff(jax.vmap(energy_factor)(gains)) < 0))


# Elastic PPO in the default run; SEAC's programs take longer to compile (slow run).
@pytest.mark.parametrize("algo", [pytest.param("seac", marks=pytest.mark.slow), "eppo"])
def test_a_run_with_the_adaptive_reward_logs_its_gain_within_the_cap(algo):
    extra = (dict(batch_size=16, buffer_size=256, warmup_steps=32, updates_per_step=2) if algo == "seac"
             else dict(unroll_length=8, minibatches=2, epochs=1))
    config = default_preset(algo, num_envs=8, total_steps=1600, eval_every=320, eval_episodes=8, actor_widths=(16,),
                            critic_widths=(16,), adaptive_reward=True, reward_gain_step=0.1, reward_gain_max=1.25,
                            **extra)
    state, history = train(config, progress=False)
    gains = [line["reward_gain"] for line in history]
    assert gains == sorted(gains) and 1.0 <= gains[0] and gains[-1] <= 1.25  # never falls, never past the cap
    assert int(state.reward_trend.count) >= 2
    plain = state_shape(dataclasses.replace(config, adaptive_reward=False), 0)["train_state"]
    assert plain.reward_trend is None  # off: the state carries nothing of it

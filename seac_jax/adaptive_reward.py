"""MOSEAC's adaptive reward (Wang and Beltrame, arXiv 2406.01521): the gain on the task
reward is raised while the trend of recent episode returns is negative, up to a cap, and
the energy weight follows from the gain.

The rule, per training iteration (docs/algorithms.md has it beside the paper's and the
authors' code's):

* each env's episode return is summed as it is collected (the rewards the agent gets, at
  the current weights); the mean return of the episodes that ended in the iteration is
  pushed into a window of the last ``reward_trend_window`` iterations that had any;
* with at least two entries, the least-squares slope of the window's entries against their
  order is the trend; a negative trend raises the gain ``g`` by ``reward_gain_step``, up
  to ``reward_gain_max``. Only filled entries count: the authors' code zero-pads its window,
  so its first decisions see a falling trend that is not there;
* the env's weights at gain ``g`` are ``alpha_task = g * alpha_task0`` and
  ``alpha_energy = alpha_energy0 * 2 * (1 - sigmoid(g - 1))`` (equal to the configured
  weights at ``g = 1``, the start; the energy weight falls toward 0 as the gain grows);
  ``alpha_time`` is left as configured.

Evaluation is always at the configured weights, so returns compare across runs. With
``adaptive_reward`` off the train state carries ``None`` and nothing here runs.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from seac_jax.env_params import EnvParams
from seac_jax.types import Transition


@struct.dataclass
class RewardTrend:
    """The adaptive reward's state (part of the train state, so a checkpoint holds it)."""

    gain: jax.Array
    """The gain g on the task reward (1 at the start)."""
    window: jax.Array
    """Mean episode returns of the last iterations that ended episodes, a ring (W,)."""
    count: jax.Array
    """Filled entries of the window (int32, <= W)."""
    head: jax.Array
    """Where the next entry goes (int32)."""
    episode_return: jax.Array
    """Return so far of each env's running episode (num_envs,)."""
    ended_sum: jax.Array
    """Sum of the returns of the episodes that ended in this iteration."""
    ended_count: jax.Array
    """How many episodes ended in this iteration."""


def trend_init(num_envs: int, window: int) -> RewardTrend:
    """Gain 1, an empty window, no return yet."""
    f32, i32 = jnp.float32, jnp.int32
    return RewardTrend(jnp.ones((), f32), jnp.zeros((window,), f32), jnp.zeros((), i32), jnp.zeros((), i32),
                       jnp.zeros((num_envs,), f32), jnp.zeros((), f32), jnp.zeros((), f32))


def initial_trend(adaptive: bool, num_envs: int, window: int) -> RewardTrend | None:
    """A trainer's starting trend: ``trend_init`` with the adaptive reward on, else None."""
    return trend_init(num_envs, window) if adaptive else None


def energy_factor(gain: jax.Array) -> jax.Array:
    """The energy weight's factor at gain g: 2 (1 - sigmoid(g - 1)), 1 at g = 1."""
    return 2.0 * (1.0 - jax.nn.sigmoid(gain - 1.0))


def weights(params: EnvParams, trend: RewardTrend | None) -> EnvParams:
    """The env constants to collect with: the reward weights at the current gain (as given without the rule)."""
    if trend is None:
        return params
    return params.replace(alpha_task=trend.gain * params.alpha_task,
                          alpha_energy=energy_factor(trend.gain) * params.alpha_energy)


def record(trend: RewardTrend | None, transition: Transition) -> RewardTrend | None:
    """Add one vectorised step's rewards to the running returns; count the episodes it ended."""
    if trend is None:
        return None
    returns = trend.episode_return + transition.reward
    ended = jnp.maximum(transition.terminated, transition.truncated)
    return trend.replace(
        episode_return=returns * (1.0 - ended),
        ended_sum=trend.ended_sum + jnp.sum(returns * ended),
        ended_count=trend.ended_count + jnp.sum(ended),
    )


def slope(window: jax.Array, count: jax.Array, head: jax.Array) -> jax.Array:
    """Least-squares slope of the ``count`` newest ring entries against their order (0 below 2 entries)."""
    w = window.shape[0]
    order = jnp.arange(w)
    # Entry k (0 = oldest) of the filled part sits at (head - count + k) mod W.
    values = window[(head - count + order) % w]
    used = order < count
    x = order.astype(jnp.float32)
    n = jnp.maximum(count, 1).astype(jnp.float32)
    x_mean = jnp.sum(jnp.where(used, x, 0.0)) / n
    y_mean = jnp.sum(jnp.where(used, values, 0.0)) / n
    dx = jnp.where(used, x - x_mean, 0.0)
    sxx = jnp.sum(dx * dx)
    return jnp.where(count >= 2, jnp.sum(dx * jnp.where(used, values - y_mean, 0.0)) / jnp.maximum(sxx, 1e-12), 0.0)


def decide(trend: RewardTrend | None, step: jax.Array, cap: jax.Array) -> RewardTrend | None:
    """End of an iteration: push its mean episode return (if any ended), raise the gain on a falling trend."""
    if trend is None:
        return None
    w = trend.window.shape[0]
    any_ended = trend.ended_count > 0
    mean = trend.ended_sum / jnp.maximum(trend.ended_count, 1.0)
    window = jnp.where(any_ended, trend.window.at[trend.head].set(mean), trend.window)
    head = jnp.where(any_ended, (trend.head + 1) % w, trend.head)
    count = jnp.where(any_ended, jnp.minimum(trend.count + 1, w), trend.count)
    falling = any_ended & (slope(window, count, head) < 0.0)
    gain = jnp.where(falling, jnp.minimum(trend.gain + step, cap), trend.gain)
    zero = jnp.zeros((), jnp.float32)
    return trend.replace(gain=gain, window=window, count=count, head=head, ended_sum=zero, ended_count=zero)

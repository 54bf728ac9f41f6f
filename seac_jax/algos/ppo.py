"""Proximal policy optimisation, serving both PPO (5 Hz env) and elastic PPO.

As with SAC, nothing here knows about durations: elastic PPO is this trainer on the env
whose action includes the duration. Equation numbers are those of Schulman et al.,
"Proximal Policy Optimization Algorithms" (arXiv 1707.06347) and "High-Dimensional
Continuous Control Using Generalized Advantage Estimation" (arXiv 1506.02438).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from brax.envs.base import State
from flax import struct

from seac_jax import adaptive_reward, shuffle
from seac_jax.adaptive_reward import RewardTrend
from seac_jax.algos.trainer import Trainer, env_and_policy, make_trainer
from seac_jax.algos.updates import commit_if_finite, gradient_step, schedule_scale, transition_discount
from seac_jax.configs import PPOConfig
from seac_jax.data_parallel import spread
from seac_jax.networks import ValueNet, deterministic_action, pre_tanh_log_prob
from seac_jax.normalization import RunningStats, normalize, stats_init, stats_update
from seac_jax.rollout import env_step_batch, reset_batch

PPOHyperparams = Any

# --------------------------------------------------------------------------- losses


def gae(rewards, values, next_values, discounts, terminated, done, lam):
    """Generalised advantage estimation (GAE paper Eq. 16), by a reverse scan over time.

    All inputs are (T, ...). ``next_values`` is V of the observation after each step (the
    terminal observation where an episode ended), so a time-limit truncation bootstraps
    from it; only a true terminal (``terminated``) zeroes it. ``done`` (terminal or
    truncated) stops the accumulation at an episode boundary.

    Returns (advantages, returns), each (T, ...).
    """
    deltas = rewards + discounts * (1.0 - terminated) * next_values - values

    def step(carry, x):
        delta, discount, d = x
        adv = delta + discount * lam * (1.0 - d) * carry
        return adv, adv

    _, adv = jax.lax.scan(step, jnp.zeros_like(deltas[0]), (deltas, discounts, done), reverse=True)
    return adv, adv + values


def clipped_surrogate_loss(log_prob, old_log_prob, advantages, clip_eps):
    """PPO paper Eq. 7, negated for minimisation: -E[min(r A, clip(r, 1-eps, 1+eps) A)]."""
    ratio = jnp.exp(log_prob - old_log_prob)
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps)
    return -jnp.mean(jnp.minimum(ratio * advantages, clipped * advantages))


def value_loss(values, old_values, returns, clip_eps):
    """Squared error to the returns (PPO paper Eq. 9's L^VF), optionally clipped around the
    rollout's values (the larger of the clipped and unclipped errors, as in baselines)."""
    clipped = old_values + jnp.clip(values - old_values, -clip_eps, clip_eps)
    return 0.5 * jnp.mean(jnp.maximum((values - returns) ** 2, (clipped - returns) ** 2))


class _Acted(NamedTuple):
    """What the rollout scan records per step, before values are computed."""

    obs: jax.Array
    pre_tanh: jax.Array
    log_prob: jax.Array
    next_obs: jax.Array
    reward: jax.Array
    terminated: jax.Array
    done: jax.Array
    discount: jax.Array


class RolloutStep(NamedTuple):
    """What PPO keeps of one vectorised env step."""

    obs: jax.Array
    pre_tanh: jax.Array
    log_prob: jax.Array
    value: jax.Array
    next_value: jax.Array
    reward: jax.Array
    terminated: jax.Array
    done: jax.Array
    discount: jax.Array


@struct.dataclass
class PPOState:
    """Everything a PPO run carries between iterations."""

    actor_params: dict
    value_params: dict
    opt_state: optax.OptState
    obs_stats: RunningStats
    env_state: State
    key: jax.Array
    env_steps: jax.Array
    updates: jax.Array
    """Minibatch gradient steps applied so far (int32)."""
    bad_update: jax.Array
    """Update count at which a non-finite loss was first seen (-1 if none)."""
    reward_trend: RewardTrend | None = None
    """The adaptive reward's gain and trend window (None without ``adaptive_reward``)."""


class PPOMetrics(NamedTuple):
    """Means over the minibatch updates of one iteration."""

    policy_loss: jax.Array
    value_loss: jax.Array
    entropy: jax.Array
    approx_kl: jax.Array
    clip_fraction: jax.Array


def make_ppo(config: PPOConfig) -> Trainer:
    """Build the PPO functions for a static config (elastic when the action has a duration)."""
    env, actor = env_and_policy(config)
    critic = ValueNet(config.critic_widths)
    num_envs, unroll = config.num_envs, config.unroll_length
    rollout_size = config.rollout_size
    minibatch = rollout_size // config.minibatches
    tx = optax.chain(
        optax.clip_by_global_norm(config.max_grad_norm),
        optax.inject_hyperparams(optax.adam)(learning_rate=1.0),  # rate set every step
    )

    def norm(stats, obs):
        return normalize(stats, obs) if config.normalize_obs else obs

    def init(key: jax.Array, hp: PPOHyperparams) -> PPOState:
        """Fresh networks, optimizer, statistics and tasks."""
        k_actor, k_value, k_env, k_run = jax.random.split(key, 4)
        obs = jnp.zeros((env.observation_size,), jnp.float32)
        params = {"actor": actor.init(k_actor, obs), "value": critic.init(k_value, obs)}
        return PPOState(
            actor_params=params["actor"],
            value_params=params["value"],
            opt_state=tx.init(params),
            obs_stats=stats_init(env.observation_size),
            env_state=reset_batch(env.with_params(hp.env), k_env, num_envs),
            key=k_run,
            env_steps=jnp.zeros((), jnp.int32),
            updates=jnp.zeros((), jnp.int32),
            bad_update=jnp.full((), -1, jnp.int32),
            reward_trend=adaptive_reward.initial_trend(config.adaptive_reward, num_envs, config.reward_trend_window),
        )

    def warmup(state: PPOState, hp: PPOHyperparams) -> PPOState:
        """PPO needs no warm-up: identity (kept so every trainer has the same shape)."""
        return state

    def policy(state: PPOState, obs: jax.Array) -> jax.Array:
        """Deterministic actions for a batch of observations."""
        mean, _ = actor.apply(state.actor_params, norm(state.obs_stats, obs))
        return deterministic_action(mean)

    def rollout(state: PPOState, hp: PPOHyperparams) -> tuple[PPOState, RolloutStep]:
        """unroll_length vectorised env steps with the current policy and frozen statistics."""

        params = adaptive_reward.weights(hp.env, state.reward_trend)

        def one_step(carry, _):
            env_state, key, trend = carry
            key, k_act = jax.random.split(key)
            obs_n = norm(state.obs_stats, env_state.obs)
            mean, log_std = actor.apply(state.actor_params, obs_n)
            pre = mean + jnp.exp(log_std) * jax.random.normal(k_act, mean.shape)
            log_prob = pre_tanh_log_prob(mean, log_std, pre)
            nxt, tr = env_step_batch(env, params, env_state, jnp.tanh(pre))
            step = _Acted(
                obs=env_state.obs,
                pre_tanh=pre,
                log_prob=log_prob,
                next_obs=tr.next_obs,
                reward=hp.reward_scale * tr.reward,
                terminated=tr.terminated,
                done=jnp.maximum(tr.terminated, tr.truncated),
                discount=transition_discount(hp.gamma, tr.elapsed, hp.reference_duration, config.time_aware_discount),
            )
            return (nxt, key, adaptive_reward.record(trend, tr)), step

        carry = (state.env_state, state.key, state.reward_trend)
        (env_state, key, trend), acted = jax.lax.scan(one_step, carry, None, unroll)
        # Values of all observations in two large batches, after the scan: much cheaper on
        # CPU than two small forward passes per step.
        steps = RolloutStep(
            obs=acted.obs,
            pre_tanh=acted.pre_tanh,
            log_prob=acted.log_prob,
            value=critic.apply(state.value_params, norm(state.obs_stats, acted.obs)),
            next_value=critic.apply(state.value_params, norm(state.obs_stats, acted.next_obs)),
            reward=acted.reward,
            terminated=acted.terminated,
            done=acted.done,
            discount=acted.discount,
        )
        return state.replace(env_state=env_state, key=key, env_steps=state.env_steps + rollout_size,
                             reward_trend=trend), steps

    def loss_fn(params, stats, batch, hp):
        obs_n = norm(stats, batch["obs"])
        mean, log_std = actor.apply(params["actor"], obs_n)
        log_prob = pre_tanh_log_prob(mean, log_std, batch["pre_tanh"])
        adv = batch["advantages"]
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        pg = clipped_surrogate_loss(log_prob, batch["log_prob"], adv, hp.clip_eps)
        values = critic.apply(params["value"], obs_n)
        vf = value_loss(values, batch["value"], batch["returns"], hp.value_clip_eps)
        # The squashed Gaussian has no closed-form entropy; the bonus uses the entropy of
        # the Gaussian before the squash. (-log pi of the rollout's own samples is not an
        # entropy: maximising it pushes the policy away from the actions it took.)
        entropy = jnp.mean(jnp.sum(log_std + 0.5 * jnp.log(2.0 * jnp.pi * jnp.e), axis=-1))
        total = pg + hp.value_coef * vf - hp.entropy_coef * entropy
        log_ratio = log_prob - batch["log_prob"]
        metrics = PPOMetrics(
            pg, vf, entropy, jnp.mean(jnp.exp(log_ratio) - 1.0 - log_ratio),
            jnp.mean((jnp.abs(jnp.exp(log_ratio) - 1.0) > hp.clip_eps).astype(jnp.float32)),
        )
        return total, metrics

    def minibatch_update(carry, batch, hp):
        params, opt_state, stats, updates, bad = carry
        (loss, metrics), grads = jax.value_and_grad(loss_fn, has_aux=True)(params, stats, batch, hp)
        lr = hp.learning_rate * schedule_scale(hp.lr_final_fraction, updates, hp.lr_horizon)
        new_params, new_opt = gradient_step(tx, grads, opt_state, params, lr)
        (params, opt_state), bad = commit_if_finite((new_params, new_opt), (params, opt_state), loss, updates, bad)
        return (params, opt_state, stats, updates + 1, bad), metrics

    def iteration(state: PPOState, hp: PPOHyperparams) -> tuple[PPOState, PPOMetrics]:
        """Roll out, compute GAE, run epochs of shuffled minibatch updates, update statistics."""
        state, steps = rollout(state, hp)
        advantages, returns = gae(
            steps.reward, steps.value, steps.next_value, steps.discount, steps.terminated, steps.done, hp.gae_lambda
        )
        flat = {
            "obs": steps.obs, "pre_tanh": steps.pre_tanh, "log_prob": steps.log_prob, "value": steps.value,
            "advantages": advantages, "returns": returns,
        }
        flat = jax.tree.map(lambda x: x.reshape((rollout_size,) + x.shape[2:]), flat)
        key, k_perm = jax.random.split(state.key)

        def epoch(carry, k):
            perm = shuffle.permutation(k, rollout_size)  # jax.random.permutation's, cheaper on CPU
            shuffled = jax.tree.map(lambda x: jnp.take(x, perm, axis=0).reshape((config.minibatches, minibatch) + x.shape[1:]), flat)
            shuffled = spread(shuffled, axis=1)  # each device takes a share of every minibatch
            return jax.lax.scan(lambda c, b: minibatch_update(c, b, hp), carry, shuffled)

        params = {"actor": state.actor_params, "value": state.value_params}
        carry = (params, state.opt_state, state.obs_stats, state.updates, state.bad_update)
        (params, opt_state, _, updates, bad), metrics = jax.lax.scan(epoch, carry, jax.random.split(k_perm, config.epochs))
        new = state.replace(
            actor_params=params["actor"],
            value_params=params["value"],
            opt_state=opt_state,
            obs_stats=stats_update(state.obs_stats, steps.obs) if config.normalize_obs else state.obs_stats,
            key=key,
            updates=updates,
            bad_update=bad,
            reward_trend=adaptive_reward.decide(state.reward_trend, hp.reward_gain_step, hp.reward_gain_max),
        )
        return new, jax.tree.map(jnp.mean, metrics)

    return make_trainer(env, init, warmup, iteration, policy, config.eval_episodes)

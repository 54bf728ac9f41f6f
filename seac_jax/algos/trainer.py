"""The shape every algorithm has: the env and policy network it starts from, a ``Trainer``
of pure functions, run for a traced number of iterations and evaluated on fresh tasks."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.configs import FIXED_RATE_DURATION, Config, spec
from seac_jax.env import PointMassEnv
from seac_jax.networks import GaussianPolicy
from seac_jax.rollout import EvalMetrics, run_episodes
from seac_jax.trace_cache import trace_cache

State = Any
Hyperparams = Any
Metrics = Any


class Trainer(NamedTuple):
    """The pure functions of one configured algorithm (no jit of their own: jit at the top).

    ``train_iterations(state, hp, n)`` takes ``n`` as data, so one compiled program runs a
    chunk of any length; it returns the metrics' means over the ``n`` iterations. Every
    function that touches the env takes ``hp`` and acts at its constants ``hp.env``, so an
    env constant is data like a learning rate (a sweep vmaps over it).
    """

    env: PointMassEnv
    init: Callable[[jax.Array, Hyperparams], State]
    """Fresh networks, optimizers, buffers and tasks."""
    warmup: Callable[[State, Hyperparams], State]
    """What comes before the first update (uniform random actions for SAC; none for PPO)."""
    iteration: Callable[[State, Hyperparams], tuple[State, Metrics]]
    """Collect and learn once."""
    train_iterations: Callable[[State, Hyperparams, jax.Array], tuple[State, Metrics]]
    evaluate: Callable[[State, jax.Array, Hyperparams], EvalMetrics]
    """Deterministic episodes on ``eval_episodes`` fresh tasks (at the env constants ``hp.env``)."""
    policy: Callable[[State, jax.Array], jax.Array]
    """Deterministic actions for a batch of observations."""
    update: Callable[[State, Hyperparams], tuple[State, Metrics]] | None = None
    """One gradient update alone, where the algorithm has one (SAC)."""


def run_iterations(iteration, state: State, hp: Hyperparams, iterations: jax.Array) -> tuple[State, Metrics]:
    """``iterations`` (traced) applications of ``iteration``; the metrics' means over them."""
    # Under jit the loop body reuses the trace eval_shape makes for the metrics' shapes
    # (tracing the iteration, env included, twice doubled the chunk's tracing time).
    iteration = trace_cache(iteration)
    zeros = jax.tree.map(lambda m: jnp.zeros(m.shape, m.dtype), jax.eval_shape(lambda: iteration(state, hp)[1]))

    def body(_, carry):
        current, total = carry
        current, metrics = iteration(current, hp)
        return current, jax.tree.map(jnp.add, total, metrics)

    iterations = jnp.asarray(iterations, jnp.int32)
    state, total = jax.lax.fori_loop(0, iterations, body, (state, zeros))
    count = jnp.maximum(iterations, 1).astype(jnp.float32)
    return state, jax.tree.map(lambda t: t / count, total)


def make_trainer(env: PointMassEnv, init, warmup, iteration, policy, eval_episodes: int, update=None) -> Trainer:
    """A Trainer from an algorithm's own pieces (the chunk runner and evaluation are shared)."""

    def train_iterations(state, hp, iterations):
        return run_iterations(iteration, state, hp, iterations)

    def evaluate(state, key, hp):
        return run_episodes(env.with_params(hp.env), lambda obs: policy(state, obs), key, eval_episodes)

    return Trainer(env, init, warmup, iteration, train_iterations, evaluate, policy, update)


def make_env(config: Config) -> PointMassEnv:
    """The env an algorithm trains on: elastic for seac/eppo, 5 Hz for sac/ppo."""
    return PointMassEnv(config.env, fixed_duration=None if spec(config.algo).elastic else FIXED_RATE_DURATION)


def env_and_policy(config: Config) -> tuple[PointMassEnv, GaussianPolicy]:
    """The env of a config and the policy network acting in it."""
    env = make_env(config)
    return env, GaussianPolicy(config.actor_widths, env.action_size)

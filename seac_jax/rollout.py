"""Acting in vmapped envs and deterministic evaluation episodes, shared by all algorithms."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import State

from seac_jax.data_parallel import per_device
from seac_jax.env import EnvParams, PointMassEnv, auto_reset_batch
from seac_jax.trace_cache import trace_cache
from seac_jax.types import Transition


def reset_batch(env: PointMassEnv, key: jax.Array, num_envs: int) -> State:
    """Independent fresh tasks for ``num_envs`` envs."""
    return jax.vmap(env.reset)(jax.random.split(key, num_envs))


# A trainer's warm-up and its training chunk step the same env at the same shapes: the
# second program reuses the first's trace of the env.
@functools.partial(trace_cache, static_argnums=0)
def env_step_batch(env: PointMassEnv, params: EnvParams, states: State, actions: jax.Array) -> tuple[State, Transition]:
    """Step every env (at the constants ``params``, which may be traced) with auto-reset and
    return the transitions it produced."""
    def step(params, states, actions):
        # While training, up to half of the envs finish in a step (SEAC tasks take ~2 steps);
        # they are reset in chunks of half the batch, the other envs are not.
        return auto_reset_batch(env.with_params(params), states, actions, max_resets=states.done.shape[0] // 2)

    # With several devices each steps (and resets) its own envs.
    nxt = per_device(step, (False, True, True))(params, states, actions)
    truncated = nxt.info["truncation"]
    transition = Transition(
        obs=states.obs,
        action=actions,
        reward=nxt.reward,
        next_obs=nxt.info["final_obs"],
        terminated=nxt.done * (1.0 - truncated),
        truncated=truncated,
        elapsed=nxt.metrics["elapsed"],
    )
    return nxt, transition


class EvalMetrics(NamedTuple):
    """Per-task outcome of evaluation episodes (one entry per task)."""

    reached_goal: jax.Array
    crashed: jax.Array
    timed_out: jax.Array
    episode_return: jax.Array
    control_steps: jax.Array
    task_time: jax.Array
    energy: jax.Array


def run_episodes(env: PointMassEnv, act: Callable[[jax.Array], jax.Array], key: jax.Array, num_episodes: int) -> EvalMetrics:
    """Run deterministic episodes on ``num_episodes`` fresh tasks drawn from ``key`` until every one has ended."""
    return play_episodes(env, act, reset_batch(env, key, num_episodes))


def play_episodes(env: PointMassEnv, act: Callable[[jax.Array], jax.Array], states: State) -> EvalMetrics:
    """Play a batch of reset ``states`` (one task each) deterministically until every one has ended.

    ``act`` maps a batch of observations to actions. Finished envs are left as they are
    (``env.step`` is a no-op once done), so the loop stops as soon as all are done.
    ``jax.vmap(env.step)`` computes the physics's rare costly parts only where needed.
    """
    max_steps = env.params.max_steps

    class Carry(NamedTuple):
        states: State
        returns: jax.Array
        t: jax.Array

    def cond(c: Carry):
        return (c.t < max_steps) & jnp.any(c.states.done < 0.5)

    def body(c: Carry):
        nxt = jax.vmap(env.step)(c.states, act(c.states.obs))
        return Carry(nxt, c.returns + nxt.reward, c.t + 1)

    def play(states: State) -> tuple[State, jax.Array]:
        zero = jnp.zeros(states.done.shape, jnp.float32)
        out = jax.lax.while_loop(cond, body, Carry(states, zero, jnp.zeros((), jnp.int32)))
        return out.states, out.returns

    # With several devices each plays its own tasks to their end.
    final, returns = per_device(play, (True,))(states)
    out = Carry(final, returns, None)
    m = out.states.metrics
    return EvalMetrics(
        reached_goal=m["reached_goal"],
        crashed=m["crashed"],
        timed_out=out.states.info["truncation"],
        episode_return=out.returns,
        control_steps=m["control_steps"],
        task_time=m["task_time"],
        energy=m["energy"],
    )


def summarize(metrics: EvalMetrics) -> dict[str, float]:
    """Rates and per-task statistics of an evaluation, as plain floats."""
    import numpy as np

    m = jax.tree.map(np.asarray, metrics)
    return {
        "success_rate": float(m.reached_goal.mean()),
        "crash_rate": float(m.crashed.mean()),
        "timeout_rate": float(m.timed_out.mean()),
        "mean_return": float(m.episode_return.mean()),
        "mean_control_steps": float(m.control_steps.mean()),
        "median_control_steps": float(np.median(m.control_steps)),
        "p90_control_steps": float(np.quantile(m.control_steps, 0.9)),
        "mean_task_time": float(m.task_time.mean()),
        "energy_per_task": float(m.energy.mean()),
        "episodes": int(m.reached_goal.shape[0]),
    }

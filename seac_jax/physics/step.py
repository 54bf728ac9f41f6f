"""One control step's physics as the task sees it: ``StepOutcome`` and the ``simulate_*`` entry points.

Physics functions take the env's constants as an argument (gymnax style), so a caller can
trace and vmap them; ``seac_jax.env`` re-exports these names.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.env_params import EnvParams
from seac_jax.physics.batched import all_batched, broadcast_unbatched, integrate_batch, plain_vmap_rule
from seac_jax.physics.discs import CRASH, GOAL, NO_EVENT
from seac_jax.physics.phases import Piece, integrate



class StepOutcome(NamedTuple):
    """What one action did to the body, before rewards."""

    pos: jax.Array
    vel: jax.Array
    elapsed: jax.Array
    """Time the step actually lasted, s (shorter than the duration on a crash)."""
    crashed: jax.Array
    reached_goal: jax.Array


def simulate_action(params: EnvParams, pos, vel, force, duration) -> tuple[jax.Array, jax.Array]:
    """Physics of one action alone (walls included, goal and obstacle not): (pos, vel).

    Args:
      params: physical constants.
      pos, vel: (2,) position (m) and velocity (m/s) before the action.
      force: (2,) commanded force in N, held constant for the whole duration.
      duration: how long the force is held, s.

    Returns:
      (pos, vel) after the action.
    """
    pos = jnp.asarray(pos, jnp.float32)
    vel = jnp.asarray(vel, jnp.float32)
    force = jnp.asarray(force, jnp.float32)
    duration = jnp.asarray(duration, jnp.float32)
    zeros = jnp.zeros((2,), jnp.float32)
    out = integrate(params, pos, vel, force, duration, zeros, zeros, with_events=False)
    return jnp.stack([out.px, out.py]), jnp.stack([out.vx, out.vy])


def _outcome(params: EnvParams, out: Piece, duration, goal) -> StepOutcome:
    """Turn the end of the phase loop into a StepOutcome (goal test included)."""
    new_pos = jnp.stack([out.px, out.py])
    crashed = out.event == CRASH
    on_goal = jnp.sum((new_pos - goal) ** 2) <= params.goal_radius**2
    if params.goal_on_path:
        reached = out.event == GOAL
    else:
        reached = on_goal & ~crashed
    elapsed = jnp.where(out.event != NO_EVENT, out.event_time, duration)
    return StepOutcome(new_pos, jnp.stack([out.vx, out.vy]), elapsed, crashed, reached)


def _step_one(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """``simulate_step`` for one body, as written (what ``jax.vmap`` of it means)."""
    out = integrate(params, pos, vel, force, duration, goal, obstacle, with_events=True)
    return _outcome(params, out, duration, goal)


def _step_many(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """``jax.vmap(_step_one)`` over a batch, computed by ``integrate_batch``."""
    out = integrate_batch(params, pos, vel, force, duration, goal, obstacle, with_events=True)
    return jax.vmap(lambda o, d, g: _outcome(params, o, d, g))(out, duration, goal)


@jax.custom_batching.custom_vmap
def simulate_step(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """One control step with the swept crash test (and goal test) applied.

    Under ``jax.vmap`` it runs ``simulate_step_batch``, which does the costly event
    solve and later phases only for the bodies that need them (the same result); with
    env constants that differ along the batch it runs the plain vmap of the one-body code.
    """
    return _step_one(params, pos, vel, force, duration, goal, obstacle)


@simulate_step.def_vmap
def _simulate_step_vmap(axis_size, in_batched, params, *args):
    if any(jax.tree.leaves(in_batched[0])):  # per-row env constants: the generic path
        return plain_vmap_rule(_step_one, axis_size, in_batched, params, *args)
    return all_batched(simulate_step_batch(params, *broadcast_unbatched(axis_size, in_batched[1:], list(args))))


@jax.custom_batching.custom_vmap
def simulate_step_batch(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """``jax.vmap(simulate_step)`` for a batch, computed by ``integrate_batch`` (same result).

    Under a further ``jax.vmap`` (seeds x envs) the two batch axes are run as one.
    """
    return _step_many(params, pos, vel, force, duration, goal, obstacle)


@simulate_step_batch.def_vmap
def _simulate_step_batch_vmap(axis_size, in_batched, params, *args):
    if any(jax.tree.leaves(in_batched[0])):
        return plain_vmap_rule(_step_many, axis_size, in_batched, params, *args)
    args = broadcast_unbatched(axis_size, in_batched[1:], list(args))
    rows = args[0].shape[1]
    flat = [a.reshape(axis_size * rows, *a.shape[2:]) for a in args]
    return all_batched(jax.tree.map(lambda a: a.reshape(axis_size, rows, *a.shape[1:]), _step_many(params, *flat)))

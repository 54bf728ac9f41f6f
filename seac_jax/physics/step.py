"""One control step's physics as the task sees it: ``StepOutcome`` and the ``simulate_*`` entry points.

Physics functions take the env's constants as an argument (gymnax style), so a caller can
trace and vmap them; ``seac_jax.env`` re-exports these names.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.env_params import EnvParams
from seac_jax.physics.batched import integrate_batch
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


def simulate_step(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """One control step with the swept crash test (and goal test) applied."""
    out = integrate(params, pos, vel, force, duration, goal, obstacle, with_events=True)
    return _outcome(params, out, duration, goal)


def simulate_step_batch(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """``jax.vmap(simulate_step)`` for a batch, computed by ``integrate_batch`` (same result)."""
    out = integrate_batch(params, pos, vel, force, duration, goal, obstacle, with_events=True)
    return jax.vmap(lambda o, d, g: _outcome(params, o, d, g))(out, duration, goal)

"""Physics that changes: a mass, friction coefficient and force limit drawn for each
episode from ranges, and a change of mass at a random moment inside an episode.

The paper motivates a variable control rate with an agent whose dynamics change (a mass
that changes mid-task); ``EnvParams.mass_range``, ``friction_range``, ``force_limit_range``
and ``mass_change_range`` turn this on. Everything is drawn at reset, inside the jitted
step, from the task's own key; nothing of it enters the observation (the policy must
cope). Off by default: then ``draw`` returns None, the env state carries nothing extra
and the step is the fixed-physics one.

The mass change models a payload released (or taken on) at zero relative velocity: the
body keeps its position and velocity, and from that moment its acceleration and its
friction (mu * m * g) are the new mass's. A payload picked up at rest would instead cut
the velocity by m / (m + dm) (momentum is conserved); that event is not modelled.
A control step that spans the moment is solved exactly in two parts, before and after.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from seac_jax.env_params import EnvParams
from seac_jax.physics import StepOutcome, simulate_step

RANGE_FIELDS = ("mass_range", "friction_range", "force_limit_range", "mass_change_range")
"""The EnvParams fields that, set, make the physics change between or inside episodes."""


@struct.dataclass
class EpisodePhysics:
    """The physical constants of one episode (carried in ``EnvState.episode``)."""

    mass: jax.Array
    """Mass until ``change_time``, kg."""
    mass_after: jax.Array
    """Mass from ``change_time`` on, kg (equal to ``mass`` without a change)."""
    change_time: jax.Array
    """Task time at which the mass changes, s (inf: it never does)."""
    friction_coefficient: jax.Array
    """Coulomb friction coefficient of this episode."""
    force_limit: jax.Array
    """Largest force per axis of this episode, N: actions in [-1, 1] scale onto it."""


def varies(params: EnvParams) -> bool:
    """Whether any range is set (static: it decides the state's structure and the step's program)."""
    return any(getattr(params, name) is not None for name in RANGE_FIELDS)


def _uniform(key: jax.Array, bounds, nominal) -> jax.Array:
    """A uniform draw in ``bounds`` = (low, high), or ``nominal`` where no range is set."""
    if bounds is None:
        return jnp.asarray(nominal, jnp.float32)
    low, high = (jnp.asarray(b, jnp.float32) for b in bounds)
    return low + (high - low) * jax.random.uniform(key, (), jnp.float32)


def draw(params: EnvParams, task_key: jax.Array) -> EpisodePhysics | None:
    """This episode's constants, from the key its task is drawn with (None: the physics does not vary)."""
    if not varies(params):
        return None
    # A key folded off the task's, so the tasks drawn are the same whether the physics varies or not.
    keys = jax.random.split(jax.random.fold_in(task_key, 1), 5)
    k_mass, k_friction, k_force, k_when, k_after = keys
    mass = _uniform(k_mass, params.mass_range, params.mass)
    changes = params.mass_change_range is not None
    return EpisodePhysics(
        mass=mass,
        mass_after=_uniform(k_after, params.mass_change_range, mass),
        change_time=(_uniform(k_when, (0.0, params.mass_change_within), 0.0) if changes
                     else jnp.full((), jnp.inf, jnp.float32)),
        friction_coefficient=_uniform(k_friction, params.friction_range, params.friction_coefficient),
        force_limit=_uniform(k_force, params.force_limit_range, params.force_limit),
    )


def constants(params: EnvParams, episode: EpisodePhysics, after_change: bool = False) -> EnvParams:
    """``params`` with this episode's mass (before or after the change), friction and force limit."""
    return params.replace(
        mass=episode.mass_after if after_change else episode.mass,
        friction_coefficient=episode.friction_coefficient,
        force_limit=episode.force_limit,
    )


def simulate_episode_step(params: EnvParams, episode: EpisodePhysics, task_time, pos, vel, force, duration,
                          goal, obstacle) -> StepOutcome:
    """``simulate_step`` with this episode's constants; a step that spans the mass change
    runs before it with the old mass and after it, from where the body got to, with the new."""
    before = constants(params, episode)
    if params.mass_change_range is None:
        return simulate_step(before, pos, vel, force, duration, goal, obstacle)
    # The part before the change (all of the step if it comes later, none if it came already).
    first = jnp.clip(episode.change_time - task_time, 0.0, duration)
    a = simulate_step(before, pos, vel, force, first, goal, obstacle)
    b = simulate_step(constants(params, episode, after_change=True), a.pos, a.vel, force, duration - first,
                      goal, obstacle)
    # A crash (or, with goal_on_path, a touch of the goal) before the change ends the step
    # there; otherwise the step ends where the second part does.
    ended = a.crashed | (a.reached_goal if params.goal_on_path else jnp.zeros((), bool))
    pick = lambda x, y: jnp.where(ended, x, y)  # noqa: E731
    return StepOutcome(
        pos=pick(a.pos, b.pos),
        vel=pick(a.vel, b.vel),
        elapsed=pick(a.elapsed, first + b.elapsed),
        crashed=pick(a.crashed, b.crashed),
        reached_goal=pick(a.reached_goal, b.reached_goal),
    )

"""EnvParams: every physical and reward constant of the point-mass task, in one dataclass.

Both the physics (``seac_jax.physics``, which takes it as an argument) and the task
(``seac_jax.env``, which re-exports it) read it; it imports neither.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from seac_jax.checks import Check, finite_float, in_range, optional_range, positive_float, positive_int


def constant(default: float, check: Check):
    """A traced constant (a pytree leaf, so it can be vmapped over) and what it allows."""
    return struct.field(pytree_node=True, default=default, metadata={"check": check})


def range_constant(check: Check):
    """An optional (low, high) range of a constant, drawn from per episode (None: off); its
    bounds are traced, whether it is set is part of the compiled program."""
    return struct.field(pytree_node=True, default=None, metadata={"check": optional_range(check), "range": True})


def static_constant(default, check: Check | None = None):
    """A constant that changes shapes or control flow: part of the compiled program."""
    return struct.field(pytree_node=False, default=default, metadata={"check": check})


NUMBER, RANGE, STATIC = "number", "range", "static"
"""The kinds of EnvParams field: a traced number (sweepable), a (low, high) range drawn
from per episode (its bounds traced, whether it is set static), a static constant."""


def field_kind(f: dataclasses.Field) -> str:
    """NUMBER, RANGE or STATIC: what kind of EnvParams field ``f`` is."""
    if not f.metadata.get("pytree_node", True):
        return STATIC
    return RANGE if f.metadata.get("range") else NUMBER


def field_names(*kinds: str) -> tuple[str, ...]:
    """The names of EnvParams' fields of the given kinds, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(EnvParams) if field_kind(f) in kinds)


def _boolean(value) -> str | None:
    return None if isinstance(value, bool) else "must be True or False"


@struct.dataclass
class EnvParams:
    """Every physical and reward constant of the task (SI units).

    Floating-point fields are traced, so they can be vmapped over for sweeps; fields
    marked static change shapes or control flow and are part of the compiled program.
    """

    world_half_size: float = constant(1.0, positive_float)
    """Half the side of the square world, in m: the world is [-L, L]^2 (2 x 2 m)."""
    mass: float = constant(20.0, positive_float)
    """Mass of the agent, kg."""
    gravity: float = constant(9.80665, in_range(0.0, 1e3))
    """Gravitational acceleration, m/s^2."""
    friction_coefficient: float = constant(0.18, in_range(0.0, 10.0))
    """Coulomb friction coefficient. The paper's table says 0.6, but the authors' code
    runs 0.18 (ice); with 0.6 (117.7 N) a 100 N per-axis force cannot move the body
    except diagonally, and the paper's ~0.9 s tasks are only reachable with 0.18."""
    force_limit: float = constant(100.0, positive_float)
    """Largest commanded force per axis, N; actions in [-1, 1] scale onto it."""
    max_speed: float = constant(2.0, positive_float)
    """Largest speed magnitude, m/s (the authors clip +x/+y only)."""
    min_duration: float = constant(0.01, positive_float)
    """Shortest control step, s (100 Hz)."""
    max_duration: float = constant(1.0, positive_float)
    """Longest control step, s (1 Hz)."""
    obstacle_radius: float = constant(0.05, positive_float)
    """Radius of the round obstacle, m."""
    goal_radius: float = constant(0.05, positive_float)
    """Radius of the round goal, m."""
    spawn_separation: float = constant(0.05, in_range(0.0, 1.0))
    """Least clearance between start, goal and obstacle at reset, m: the start is at
    least this far outside both discs and the discs are this far apart."""
    goal_reward: float = constant(100.0, finite_float)
    """Task reward r on reaching the goal."""
    crash_reward: float = constant(-100.0, finite_float)
    """Task reward r on touching the obstacle."""
    distance_penalty: float = constant(1.0, finite_float)
    """Otherwise r = -distance_penalty * distance to the goal after the step."""
    energy_per_step: float = constant(1.0, finite_float)
    """Energy of one control step (computation), J: the paper's epsilon."""
    alpha_task: float = constant(1.0, finite_float)
    """Weight of the task reward r."""
    alpha_energy: float = constant(1.0, finite_float)
    """Weight of the per-step energy cost."""
    alpha_time: float = constant(1.0, finite_float)
    """Weight of the time cost per second the step lasted."""
    mass_range: tuple[float, float] | None = range_constant(positive_float)
    """Draw each episode's mass uniformly from [low, high] kg (None: always ``mass``)."""
    friction_range: tuple[float, float] | None = range_constant(in_range(0.0, 10.0))
    """Draw each episode's friction coefficient uniformly from [low, high] (None: always
    ``friction_coefficient``)."""
    force_limit_range: tuple[float, float] | None = range_constant(positive_float)
    """Draw each episode's force limit uniformly from [low, high] N (None: always
    ``force_limit``); actions in [-1, 1] scale onto the episode's limit."""
    mass_change_range: tuple[float, float] | None = range_constant(positive_float)
    """Change the mass once in each episode, at a moment drawn uniformly in
    [0, mass_change_within] s, to a mass drawn uniformly from [low, high] kg; position
    and velocity carry on (a payload released at zero relative speed). None: no change."""
    mass_change_within: float = constant(1.0, positive_float)
    """The mass change comes within this much simulated time of the episode's start, s."""
    max_steps: int = static_constant(500, positive_int)
    """Control steps per episode before truncation (static)."""
    substeps: int = static_constant(5, positive_int)
    """Most phases per control step (static). Each phase is solved exactly and ends at
    a stop, the onset of the speed limit or a wall contact; a step with more such
    events than this ends where its last phase got to (5 covers all but ~1 in 4 000
    random steps, see docs/physics.md)."""
    goal_on_path: bool = static_constant(False, _boolean)
    """If True, any touch of the goal along the path counts (static). Off by default:
    the controller must end a control step on the goal, which is what makes choosing
    the duration matter."""

    def problem(self) -> str | None:
        """The first bad constant as 'name=value what is allowed', else None."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            issue = f.metadata["check"](value)
            if issue:
                return f"{f.name}={value!r} {issue}"
        if self.min_duration > self.max_duration:
            return f"min_duration={self.min_duration!r} must be <= max_duration={self.max_duration!r}"
        return None

    def structure(self) -> EnvParams:
        """These constants with every traced number at its default: what a compiled program
        depends on (the static fields, and which ranges are set; their bounds are kept too,
        since a program could not tell them from a default)."""
        return EnvParams(**{name: getattr(self, name) for name in field_names(STATIC, RANGE)})

    @property
    def friction_force(self) -> jax.Array:
        """Magnitude of Coulomb friction, N."""
        return jnp.asarray(self.friction_coefficient * self.mass * self.gravity)

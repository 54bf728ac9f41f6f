"""EnvParams: every physical and reward constant of the point-mass task, in one dataclass.

Both the physics (``seac_jax.physics``, which takes it as an argument) and the task
(``seac_jax.env``, which re-exports it) read it; it imports neither.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class EnvParams:
    """Every physical and reward constant of the task (SI units).

    Floating-point fields are traced, so they can be vmapped over for sweeps; fields
    marked static change shapes or control flow and are part of the compiled program.
    """

    world_half_size: float = 1.0
    """Half the side of the square world, in m: the world is [-L, L]^2 (2 x 2 m)."""
    mass: float = 20.0
    """Mass of the agent, kg."""
    gravity: float = 9.80665
    """Gravitational acceleration, m/s^2."""
    friction_coefficient: float = 0.18
    """Coulomb friction coefficient. The paper's table says 0.6, but the authors' code
    runs 0.18 (ice); with 0.6 (117.7 N) a 100 N per-axis force cannot move the body
    except diagonally, and the paper's ~0.9 s tasks are only reachable with 0.18."""
    force_limit: float = 100.0
    """Largest commanded force per axis, N; actions in [-1, 1] scale onto it."""
    max_speed: float = 2.0
    """Largest speed magnitude, m/s (the authors clip +x/+y only)."""
    min_duration: float = 0.01
    """Shortest control step, s (100 Hz)."""
    max_duration: float = 1.0
    """Longest control step, s (1 Hz)."""
    obstacle_radius: float = 0.05
    """Radius of the round obstacle, m."""
    goal_radius: float = 0.05
    """Radius of the round goal, m."""
    spawn_separation: float = 0.05
    """Least clearance between start, goal and obstacle at reset, m: the start is at
    least this far outside both discs and the discs are this far apart."""
    goal_reward: float = 100.0
    """Task reward r on reaching the goal."""
    crash_reward: float = -100.0
    """Task reward r on touching the obstacle."""
    distance_penalty: float = 1.0
    """Otherwise r = -distance_penalty * distance to the goal after the step."""
    energy_per_step: float = 1.0
    """Energy of one control step (computation), J: the paper's epsilon."""
    alpha_task: float = 1.0
    """Weight of the task reward r."""
    alpha_energy: float = 1.0
    """Weight of the per-step energy cost."""
    alpha_time: float = 1.0
    """Weight of the time cost per second the step lasted."""
    max_steps: int = struct.field(pytree_node=False, default=500)
    """Control steps per episode before truncation (static)."""
    substeps: int = struct.field(pytree_node=False, default=5)
    """Most phases per control step (static). Each phase is solved exactly and ends at
    a stop, the onset of the speed limit or a wall contact; a step with more such
    events than this ends where its last phase got to (5 covers all but ~1 in 4 000
    random steps, see docs/physics.md)."""
    goal_on_path: bool = struct.field(pytree_node=False, default=False)
    """If True, any touch of the goal along the path counts (static). Off by default:
    the controller must end a control step on the goal, which is what makes choosing
    the duration matter."""

    @property
    def friction_force(self) -> jax.Array:
        """Magnitude of Coulomb friction, N."""
        return jnp.asarray(self.friction_coefficient * self.mass * self.gravity)

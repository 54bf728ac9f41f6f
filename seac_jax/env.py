"""The point-mass task of the SEAC paper: a 2-D Newtonian body with Coulomb friction.

The agent is a point of mass ``m`` in a square world with one round obstacle and one
round goal. Each action is a constant force held for a duration (elastic time step,
SEAC) or for a fixed 0.2 s (the paper's 5 Hz baselines). Everything here is written
for one instance; batch it with ``jax.vmap``.

Physics, done correctly (the authors' code gets each of these wrong, see
``docs/physics.md``):

* Kinetic friction ``mu*m*g`` opposes the velocity. It can bring the body to rest but
  never reverses or starts motion; at rest the body stays put while ``|F| <= mu*m*g``.
* The speed *magnitude* never exceeds ``max_speed``.
* Walls keep the position inside the world, zero the velocity component into the
  wall, and cancel the force component pushing into a wall the body rests against.
* A crash is decided on the swept path: a fast step through the obstacle ends where
  the path first touches it.

Integration: each control step is split into ``substeps`` equal pieces. Within a
piece the friction direction is frozen at a predicted mid-piece heading and the
motion along that heading is solved in closed form, events included (stop, reversal,
saturation at the speed limit, wall contact). Straight-line (1-D) motion is therefore
exact for any duration; curved 2-D motion converges as the piece shrinks (the tests
compare it with a fine float64 integration of the same equations).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from flax import struct

# Event codes inside one control step.
_NO_EVENT = 0
_CRASH = 1
_GOAL = 2

# Speeds and forces below these are treated as zero (float32 round-off).
_TINY = 1e-12
# Largest velocity turn per integration piece (rad), and the shortest piece as a
# fraction of an even split; see _integrate.
_MAX_TURN = 0.5
_MIN_PIECE_FRACTION = 0.1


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
    substeps: int = struct.field(pytree_node=False, default=16)
    """Integration pieces per control step (static). 1-D motion is exact for any value;
    2-D curvature error shrinks with it."""
    goal_on_path: bool = struct.field(pytree_node=False, default=False)
    """If True, any touch of the goal along the path counts (static). Off by default:
    the controller must end a control step on the goal, which is what makes choosing
    the duration matter."""

    @property
    def friction_force(self) -> jax.Array:
        """Magnitude of Coulomb friction, N."""
        return jnp.asarray(self.friction_coefficient * self.mass * self.gravity)


@struct.dataclass
class EnvState:
    """The physical state of one task, carried as ``State.pipeline_state``."""

    pos: jax.Array
    """Agent position (2,), m."""
    vel: jax.Array
    """Agent velocity (2,), m/s."""
    goal: jax.Array
    """Goal centre (2,), m."""
    obstacle: jax.Array
    """Obstacle centre (2,), m."""
    last_duration: jax.Array
    """Duration of the last control step, s (0 after reset)."""
    last_force: jax.Array
    """Force of the last control step (2,), N (0 after reset)."""
    control_steps: jax.Array
    """Control steps taken in this episode (int32)."""
    task_time: jax.Array
    """Simulated time elapsed in this episode, s."""
    key: jax.Array
    """PRNG key for the next task drawn by auto-reset."""


class StepOutcome(NamedTuple):
    """What one action did to the body, before rewards."""

    pos: jax.Array
    vel: jax.Array
    elapsed: jax.Array
    """Time the step actually lasted, s (shorter than the duration on a crash)."""
    crashed: jax.Array
    reached_goal: jax.Array


# --------------------------------------------------------------------------- physics


def _ramp(speed0, accel, duration, max_speed):
    """Speed and distance after accelerating at ``accel >= 0`` from ``speed0``, saturating."""
    time_to_limit = (max_speed - speed0) / jnp.maximum(accel, _TINY)
    t_ramp = jnp.clip(time_to_limit, 0.0, duration)
    speed = jnp.minimum(speed0 + accel * t_ramp, max_speed)
    distance = speed0 * t_ramp + 0.5 * accel * t_ramp**2 + max_speed * (duration - t_ramp)
    return speed, distance


def _line_motion(speed0, force_along, friction, mass, duration, max_speed):
    """Exact 1-D motion along a fixed heading with Coulomb friction, up to a stop.

    ``speed0 >= 0`` is the speed along the heading, ``force_along`` the force along it.
    Returns (final speed, distance, time moving): the body either is driven for the
    whole ``duration`` (saturating at ``max_speed``) or brakes; if it comes to rest
    within ``duration``, the time moving is the stopping time and the speed is 0.
    """
    accel = (force_along - friction) / mass
    fwd_speed, fwd_dist = _ramp(speed0, jnp.maximum(accel, 0.0), duration, max_speed)
    decel = jnp.maximum(-accel, _TINY)
    t_stop = jnp.minimum(speed0 / decel, duration)
    brake_speed = jnp.maximum(speed0 - decel * t_stop, 0.0)
    brake_dist = speed0 * t_stop - 0.5 * decel * t_stop**2
    braking = accel < 0.0
    speed = jnp.where(braking, brake_speed, fwd_speed)
    distance = jnp.where(braking, brake_dist, fwd_dist)
    t_moving = jnp.where(braking, t_stop, duration)
    return speed, distance, t_moving


class _Piece(NamedTuple):
    """Carry of the substep loop: state of the body within one control step."""

    px: jax.Array
    py: jax.Array
    vx: jax.Array
    vy: jax.Array
    event: jax.Array
    """_NO_EVENT until a crash (or, with goal_on_path, a goal touch) ends the step."""
    event_time: jax.Array
    """Time simulated so far within the step; frozen at the event time once one happens."""


def _first_touch(x0, y0, dx, dy, cx, cy, radius):
    """Fraction in [0, 1] of segment (x0,y0)+s*(dx,dy) where it first enters a disc, else 2."""
    ex, ey = x0 - cx, y0 - cy
    a = dx * dx + dy * dy
    half_b = ex * dx + ey * dy
    c = ex * ex + ey * ey - radius * radius
    disc = half_b * half_b - a * c
    # Stable smaller root: s = c / (-half_b + sqrt(disc)) for an approaching segment.
    denom = -half_b + jnp.sqrt(jnp.maximum(disc, 0.0))
    s = c / jnp.maximum(denom, _TINY)
    hit = (disc >= 0.0) & (half_b < 0.0) & (s <= 1.0)
    inside = c <= 0.0
    return jnp.where(inside, 0.0, jnp.where(hit, s, 2.0))


def _advance(params: EnvParams, px, py, vx, vy, fx, fy, h):
    """Free motion over one piece of length ``h`` (walls and events are the caller's)."""
    friction = params.friction_force
    mass = params.mass
    vmax = params.max_speed
    speed = jnp.sqrt(vx * vx + vy * vy)
    force = jnp.sqrt(fx * fx + fy * fy)
    moving = speed > _TINY
    # Heading: the velocity when moving, else the force (motion from rest is straight).
    inv_speed = 1.0 / jnp.maximum(speed, _TINY)
    inv_force = 1.0 / jnp.maximum(force, _TINY)
    ux = jnp.where(moving, vx * inv_speed, fx * inv_force)
    uy = jnp.where(moving, vy * inv_speed, fy * inv_force)
    # Predict the mid-piece heading: the force across the heading turns the velocity;
    # the force along it (minus friction) changes its length. Along a line the
    # prediction is the heading itself, so 1-D motion stays exact.
    f_along = fx * ux + fy * uy
    qx, qy = fx - f_along * ux, fy - f_along * uy
    half_h = 0.5 * h
    s_mid = jnp.maximum(speed + (f_along - friction) / mass * half_h, 0.0)
    dx_ = ux * s_mid + qx / mass * half_h
    dy_ = uy * s_mid + qy / mass * half_h
    d_norm = jnp.sqrt(dx_ * dx_ + dy_ * dy_)
    # A body predicted to stop before mid-piece brakes along its current heading.
    use_pred = moving & (s_mid > 0.0) & (d_norm > _TINY)
    inv_d = 1.0 / jnp.maximum(d_norm, _TINY)
    hx = jnp.where(use_pred, dx_ * inv_d, ux)
    hy = jnp.where(use_pred, dy_ * inv_d, uy)
    # Split velocity and force along the heading (friction acts there) and across it.
    nx, ny = -hy, hx
    s_along = jnp.maximum(vx * hx + vy * hy, 0.0)
    s_across = vx * nx + vy * ny
    f_h = fx * hx + fy * hy
    f_n = fx * nx + fy * ny
    s_new, dist, t_moving = _line_motion(s_along, f_h, friction, mass, h, vmax)
    # Across the heading the force acts without friction until the body stops.
    a_n = f_n / mass
    w_new = s_across + a_n * t_moving
    cross = s_across * t_moving + 0.5 * a_n * t_moving * t_moving
    # If the motion along the heading stopped inside the piece, the body restarts as a
    # straight ramp along the force, keeping the part of its remaining (cross-heading)
    # velocity that lies along the force. Along a line that velocity is 0 and braking
    # then reversing is exact; near a stop in 2-D the dropped part is small.
    stopped = t_moving < h
    gx, gy = fx * inv_force, fy * inv_force
    restart_speed = jnp.clip(w_new * (nx * gx + ny * gy), 0.0, vmax)
    rest_accel = jnp.maximum(force - friction, 0.0) / mass
    r_speed, r_dist = _ramp(restart_speed, rest_accel, h - t_moving, vmax)
    nvx = jnp.where(stopped, r_speed * gx, s_new * hx + w_new * nx)
    nvy = jnp.where(stopped, r_speed * gy, s_new * hy + w_new * ny)
    npx = px + dist * hx + cross * nx + jnp.where(stopped, r_dist * gx, 0.0)
    npy = py + dist * hy + cross * ny + jnp.where(stopped, r_dist * gy, 0.0)
    # At the speed limit with the force still driving it, the body keeps the limit
    # speed and only turns toward the force: with u = tan(theta/2) of the angle to the
    # force, u(t) = u0 exp(-|F| t / (m vmax)), integrated in closed form.
    v_along_g = vx * gx + vy * gy
    saturated = moving & (speed >= vmax * (1.0 - 1e-5)) & (v_along_g * inv_speed * force >= friction)
    perp_x, perp_y = vx - v_along_g * gx, vy - v_along_g * gy
    perp_norm = jnp.sqrt(perp_x * perp_x + perp_y * perp_y)
    ex = perp_x / jnp.maximum(perp_norm, _TINY)
    ey = perp_y / jnp.maximum(perp_norm, _TINY)
    cos0 = jnp.clip(v_along_g * inv_speed, -1.0, 1.0)
    sin0 = perp_norm * inv_speed
    u0 = sin0 / jnp.maximum(1.0 + cos0, _TINY)
    turn_rate = force / (mass * vmax)
    u1 = u0 * jnp.exp(-turn_rate * h)
    inv_rate = 1.0 / jnp.maximum(turn_rate, _TINY)
    x_g = vmax * h + vmax * inv_rate * jnp.log((1.0 + u1 * u1) / (1.0 + u0 * u0))
    x_e = 2.0 * vmax * inv_rate * jnp.arctan((u0 - u1) / (1.0 + u0 * u1))
    cos1 = (1.0 - u1 * u1) / (1.0 + u1 * u1)
    sin1 = 2.0 * u1 / (1.0 + u1 * u1)
    nvx = jnp.where(saturated, vmax * (cos1 * gx + sin1 * ex), nvx)
    nvy = jnp.where(saturated, vmax * (cos1 * gy + sin1 * ey), nvy)
    npx = jnp.where(saturated, px + x_g * gx + x_e * ex, npx)
    npy = jnp.where(saturated, py + x_g * gy + x_e * ey, npy)
    # The speed limit bounds the magnitude.
    new_speed = jnp.sqrt(nvx * nvx + nvy * nvy)
    scale = jnp.minimum(1.0, vmax / jnp.maximum(new_speed, _TINY))
    return npx, npy, nvx * scale, nvy * scale


def _wall_fraction(p0, p1, half):
    """Fraction of the chord p0 -> p1 at which it leaves [-half, half], else 2."""
    out_hi = (p1 > half) & (p0 < half)
    out_lo = (p1 < -half) & (p0 > -half)
    wall = jnp.where(out_hi, half, -half)
    frac = (wall - p0) / jnp.where(out_hi | out_lo, p1 - p0, 1.0)
    return jnp.where(out_hi | out_lo, jnp.clip(frac, 0.0, 1.0), 2.0), wall


def _integrate(params: EnvParams, pos, vel, force, duration, goal, obstacle, with_events: bool):
    """Run the piece loop for one control step; a crash (or goal touch) ends it early.

    Pieces are adaptive within a fixed count: each takes the remaining time split evenly
    over the pieces left, shortened where the velocity would turn by more than
    ``_MAX_TURN`` rad (slow bodies under a sideways force turn fast), and cut at the
    first wall contact so that the contact happens where and when it should. One extra
    piece after the ``k`` even ones covers whatever time those cuts left over.
    """
    k = params.substeps
    half = params.world_half_size
    mass = params.mass
    fx0, fy0 = force[0], force[1]
    zero_i = jnp.zeros((), jnp.int32)
    init = _Piece(pos[0], pos[1], vel[0], vel[1], zero_i, jnp.zeros_like(duration))

    def body(i, piece: _Piece) -> _Piece:
        px, py, vx, vy = piece.px, piece.py, piece.vx, piece.vy
        # A wall the body rests against cancels the force component pushing into it.
        fx = jnp.where(((px >= half) & (fx0 > 0)) | ((px <= -half) & (fx0 < 0)), 0.0, fx0)
        fy = jnp.where(((py >= half) & (fy0 > 0)) | ((py <= -half) & (fy0 < 0)), 0.0, fy0)
        remaining = duration - piece.event_time
        nominal = remaining / jnp.maximum(k - i, 1).astype(remaining.dtype)
        speed = jnp.sqrt(vx * vx + vy * vy)
        turn = jnp.abs(fx * vy - fy * vx) * nominal / (mass * jnp.maximum(speed * speed, _TINY))
        shrink = jnp.clip(_MAX_TURN / jnp.maximum(turn, _TINY), _MIN_PIECE_FRACTION, 1.0)
        last = i == k
        h = jnp.where(last, remaining, nominal * jnp.where(speed > _TINY, shrink, 1.0))
        npx, npy, nvx, nvy = _advance(params, px, py, vx, vy, fx, fy, h)
        dx, dy = npx - px, npy - py
        # Cut the piece at the first wall contact (not on the last piece, which must
        # finish the step; there the clip below stands in for it).
        s_wx, wall_x = _wall_fraction(px, npx, half)
        s_wy, wall_y = _wall_fraction(py, npy, half)
        s_wx = jnp.where(last, 2.0, s_wx)
        s_wy = jnp.where(last, 2.0, s_wy)
        if with_events:
            s_crash = _first_touch(px, py, dx, dy, obstacle[0], obstacle[1], params.obstacle_radius)
            if params.goal_on_path:
                s_goal = _first_touch(px, py, dx, dy, goal[0], goal[1], params.goal_radius)
            else:
                s_goal = jnp.full_like(s_crash, 2.0)
        else:
            s_crash = s_goal = jnp.full_like(s_wx, 2.0)
        s_event = jnp.minimum(s_crash, s_goal)
        frac = jnp.minimum(jnp.minimum(jnp.minimum(s_wx, s_wy), s_event), 1.0)
        hit = s_event <= frac
        # The earlier touch along the path wins; on a tie the crash does.
        code = jnp.where(s_crash <= s_goal, _CRASH, _GOAL).astype(jnp.int32)
        qx, qy = px + frac * dx, py + frac * dy
        wvx, wvy = vx + frac * (nvx - vx), vy + frac * (nvy - vy)
        on_x = s_wx <= frac
        on_y = s_wy <= frac
        qx = jnp.where(on_x, wall_x, qx)
        qy = jnp.where(on_y, wall_y, qy)
        # Walls: keep the body inside and drop the velocity component into the wall.
        wvx = jnp.where(qx >= half, jnp.minimum(wvx, 0.0), jnp.where(qx <= -half, jnp.maximum(wvx, 0.0), wvx))
        wvy = jnp.where(qy >= half, jnp.minimum(wvy, 0.0), jnp.where(qy <= -half, jnp.maximum(wvy, 0.0), wvy))
        qx = jnp.clip(qx, -half, half)
        qy = jnp.clip(qy, -half, half)
        event = jnp.where(hit, code, zero_i)
        t = piece.event_time + frac * h
        # Once an event has ended the step, the body stays where it was.
        done = piece.event != _NO_EVENT
        return _Piece(
            jnp.where(done, px, qx),
            jnp.where(done, py, qy),
            jnp.where(done, vx, wvx),
            jnp.where(done, vy, wvy),
            jnp.where(done, piece.event, event),
            jnp.where(done, piece.event_time, t),
        )

    # k even pieces plus one that finishes whatever wall cuts left over (usually nothing).
    return jax.lax.fori_loop(0, k + 1, body, init)


def _sanitize(x: jax.Array, low, high) -> jax.Array:
    """Non-finite entries become 0, the rest are clipped to [low, high]."""
    x = jnp.asarray(x, jnp.float32)
    return jnp.clip(jnp.where(jnp.isfinite(x), x, 0.0), low, high)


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
    out = _integrate(params, pos, vel, force, duration, zeros, zeros, with_events=False)
    return jnp.stack([out.px, out.py]), jnp.stack([out.vx, out.vy])


def simulate_step(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """One control step with the swept crash test (and goal test) applied."""
    out = _integrate(params, pos, vel, force, duration, goal, obstacle, with_events=True)
    new_pos = jnp.stack([out.px, out.py])
    crashed = out.event == _CRASH
    on_goal = jnp.sum((new_pos - goal) ** 2) <= params.goal_radius**2
    if params.goal_on_path:
        reached = out.event == _GOAL
    else:
        reached = on_goal & ~crashed
    elapsed = jnp.where(out.event != _NO_EVENT, out.event_time, duration)
    return StepOutcome(new_pos, jnp.stack([out.vx, out.vy]), elapsed, crashed, reached)


# --------------------------------------------------------------------------- tasks


# Candidate layouts drawn per reset: a layout is invalid with probability ~3.3% at the
# default sizes, so all 6 fail with probability ~1e-9; then a fixed valid layout is used.
_RESET_CANDIDATES = 6


def sample_task(params: EnvParams, key: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Draw (start, goal, obstacle) uniformly in the world, subject to the spawn rules.

    Rejection sampling with a fixed number of candidates, so the cost is bounded and
    jittable: the first valid candidate is the exact conditional-uniform draw.
    """
    half = params.world_half_size
    pts = jax.random.uniform(key, (_RESET_CANDIDATES, 3, 2), jnp.float32, -half, half)
    start, goal, obstacle = pts[:, 0], pts[:, 1], pts[:, 2]
    sep = params.spawn_separation

    def far(a, b, dist):
        return jnp.sum((a - b) ** 2, axis=-1) >= dist**2

    valid = (
        far(start, obstacle, params.obstacle_radius + sep)
        & far(start, goal, params.goal_radius + sep)
        & far(goal, obstacle, params.goal_radius + params.obstacle_radius + sep)
    )
    idx = jnp.argmax(valid)
    fallback = jnp.array([[-0.5, -0.5], [0.5, 0.5], [0.0, 0.0]], jnp.float32) * half
    any_valid = jnp.any(valid)
    pick = lambda cand, fb: jnp.where(any_valid, cand[idx], fb)  # noqa: E731
    return pick(start, fallback[0]), pick(goal, fallback[1]), pick(obstacle, fallback[2])


def observe(params: EnvParams, s: EnvState) -> jax.Array:
    """The 11-number observation, each entry in [-1, 1]."""
    half = params.world_half_size
    return jnp.concatenate(
        [
            s.pos / half,
            s.obstacle / half,
            s.goal / half,
            s.vel / params.max_speed,
            jnp.reshape(s.last_duration / params.max_duration, (1,)),
            s.last_force / params.force_limit,
        ]
    )


# --------------------------------------------------------------------------- brax env


class PointMassEnv(Env):
    """The paper's point-mass task as a Brax ``Env``.

    Elastic (SEAC): action = (duration, force_x, force_y), each in [-1, 1]; the duration
    maps affinely onto [min_duration, max_duration], forces scale by ``force_limit``.
    Fixed rate (``fixed_duration=0.2``): action = (force_x, force_y), every step lasts
    ``fixed_duration`` seconds. ``step`` never resets: a finished task keeps its
    terminal state; see :func:`auto_reset_step`.
    """

    def __init__(self, params: EnvParams = EnvParams(), fixed_duration: float | None = None):  # noqa: B008
        if fixed_duration is not None:
            fd = float(fixed_duration)
            if not (params.min_duration <= fd <= params.max_duration):
                raise ValueError(
                    f"fixed_duration={fixed_duration!r} is outside the allowed range "
                    f"[{params.min_duration}, {params.max_duration}] s"
                )
            fixed_duration = fd
        self.params = params
        self.fixed_duration = fixed_duration

    @property
    def observation_size(self) -> int:
        return 11

    @property
    def action_size(self) -> int:
        return 2 if self.fixed_duration is not None else 3

    @property
    def backend(self) -> str:
        return "seac_jax"

    def action_to_command(self, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Map a normalised action to (duration in s, force (2,) in N)."""
        p = self.params
        action = _sanitize(action, -1.0, 1.0)
        if self.fixed_duration is None:
            duration = p.min_duration + 0.5 * (action[0] + 1.0) * (p.max_duration - p.min_duration)
            force = action[1:3] * p.force_limit
        else:
            duration = jnp.full((), self.fixed_duration, jnp.float32)
            force = action[0:2] * p.force_limit
        return jnp.asarray(duration, jnp.float32), force

    def reset(self, rng: jax.Array) -> State:
        """Start a fresh task from ``rng``."""
        task_key, next_key = jax.random.split(rng)
        start, goal, obstacle = sample_task(self.params, task_key)
        s = EnvState(
            pos=start,
            vel=jnp.zeros((2,), jnp.float32),
            goal=goal,
            obstacle=obstacle,
            last_duration=jnp.zeros((), jnp.float32),
            last_force=jnp.zeros((2,), jnp.float32),
            control_steps=jnp.zeros((), jnp.int32),
            task_time=jnp.zeros((), jnp.float32),
            key=next_key,
        )
        zero = jnp.zeros((), jnp.float32)
        metrics = {
            "reached_goal": zero,
            "crashed": zero,
            "control_steps": zero,
            "task_time": zero,
            "energy": zero,
            "elapsed": zero,
        }
        obs = observe(self.params, s)
        # final_obs is kept in every state so that stepped and auto-reset states share
        # one pytree structure (lax.scan needs that); auto_reset_step fills it.
        info = {"truncation": zero, "final_obs": obs}
        return State(s, obs, zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        """Apply one action; a finished task (done == 1) is left unchanged."""
        p = self.params
        s: EnvState = state.pipeline_state
        duration, force = self.action_to_command(action)
        out = simulate_step(p, s.pos, s.vel, force, duration, s.goal, s.obstacle)
        steps = s.control_steps + 1
        task_time = s.task_time + out.elapsed
        terminal = out.crashed | out.reached_goal
        truncated = (~terminal) & (steps >= p.max_steps)
        distance = jnp.sqrt(jnp.sum((out.pos - s.goal) ** 2))
        task_reward = jnp.where(
            out.reached_goal,
            p.goal_reward,
            jnp.where(out.crashed, p.crash_reward, -p.distance_penalty * distance),
        )
        reward = p.alpha_task * task_reward - p.alpha_energy * p.energy_per_step - p.alpha_time * out.elapsed
        new_s = s.replace(
            pos=out.pos,
            vel=out.vel,
            last_duration=duration,
            last_force=force,
            control_steps=steps,
            task_time=task_time,
        )
        f32 = jnp.float32
        # Start from the incoming metrics: wrappers (Brax's among them) add their own keys.
        metrics = {
            **state.metrics,
            "reached_goal": out.reached_goal.astype(f32),
            "crashed": out.crashed.astype(f32),
            "control_steps": steps.astype(f32),
            "task_time": task_time,
            "energy": steps.astype(f32) * p.energy_per_step,
            "elapsed": out.elapsed,
        }
        new = State(
            new_s,
            observe(p, new_s),
            jnp.asarray(reward, f32),
            (terminal | truncated).astype(f32),
            metrics,
            {**state.info, "truncation": truncated.astype(f32)},
        )
        # A finished task keeps its terminal state: step is a no-op once done.
        finished = state.done > 0.5
        return jax.tree.map(lambda old, nw: jnp.where(finished, old, nw), state.replace(reward=jnp.zeros_like(state.reward)), new)


def auto_reset_step(env: PointMassEnv, state: State, action: jax.Array) -> State:
    """Step, then give a finished task a fresh random task (unlike Brax's AutoResetWrapper,
    which replays the first state).

    The returned state is the new task's first state where the step finished a task;
    the transition's terminal observation stays available in ``info["final_obs"]``,
    with ``done`` and ``info["truncation"]`` describing the finished step, so learners
    can bootstrap at the time limit. ``metrics`` describe the finished step.
    """
    # The state handed in is always live (a finished task was replaced last call), so
    # its done flag, which describes the previous transition, must not freeze it.
    nxt = env.step(state.replace(done=jnp.zeros_like(state.done)), action)
    s: EnvState = nxt.pipeline_state
    fresh = env.reset(s.key)
    finished = nxt.done > 0.5
    new_ps = jax.tree.map(lambda a, b: jnp.where(finished, a, b), fresh.pipeline_state, s)
    obs = jnp.where(finished, fresh.obs, nxt.obs)
    info = {**nxt.info, "final_obs": nxt.obs}
    # done is reported for the transition; the state itself is live again.
    return nxt.replace(pipeline_state=new_ps, obs=obs, info=info)


def auto_reset_batch(env: PointMassEnv, states: State, actions: jax.Array, max_resets: int | None = None) -> State:
    """``jax.vmap(auto_reset_step)`` over a batch, drawing fresh tasks only where needed.

    Resetting costs more than a step (rejection sampling draws 36 numbers), and under vmap
    every env pays for it every step. Here, when at most ``max_resets`` envs (default
    1/8 of the batch) finished, only those are reset; otherwise all are, as vmap would.
    The result equals ``jax.vmap(auto_reset_step, in_axes=(None, 0, 0))`` exactly: each
    finished env's new task comes from its own key either way.
    """
    n = states.done.shape[0]
    m = max(1, n // 8) if max_resets is None else max(1, min(int(max_resets), n))
    nxt = jax.vmap(env.step)(states.replace(done=jnp.zeros_like(states.done)), actions)
    finished = nxt.done > 0.5
    ps: EnvState = nxt.pipeline_state

    def reset_few(_):
        # Indices of the finished envs; n (out of range) pads the list, and writes to it
        # are dropped.
        idx = jnp.nonzero(finished, size=m, fill_value=n)[0]
        fresh = jax.vmap(env.reset)(jnp.take(ps.key, idx, axis=0, mode="clip"))
        new_ps = jax.tree.map(lambda a, f: a.at[idx].set(f, mode="drop"), ps, fresh.pipeline_state)
        return new_ps, nxt.obs.at[idx].set(fresh.obs, mode="drop")

    def reset_all(_):
        fresh = jax.vmap(env.reset)(ps.key)
        pick = lambda a, b: jnp.where(jnp.reshape(finished, (n,) + (1,) * (a.ndim - 1)), a, b)  # noqa: E731
        return jax.tree.map(pick, fresh.pipeline_state, ps), pick(fresh.obs, nxt.obs)

    new_ps, obs = jax.lax.cond(jnp.sum(finished) <= m, reset_few, reset_all, None)
    info = {**nxt.info, "final_obs": nxt.obs}
    return nxt.replace(pipeline_state=new_ps, obs=obs, info=info)

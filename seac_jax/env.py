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

Integration: none in the numerical sense. Constant force plus Coulomb friction and the
speed limit has a closed-form solution; a control step is a short sequence of phases
(``seac_jax.motion``), each solved exactly up to its end or its first event (stop, speed
limit, wall contact, obstacle). Straight and curved motion alike match a fine float64
integration to its own error (``docs/physics.md``). ``PointMassEnv.step`` is written for
one instance; ``PointMassEnv.step_batch`` computes the same for a batch, running the
rare costly parts (event solves, later phases) only for the bodies that need them.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from flax import struct

from seac_jax import motion

# Event codes inside one control step.
_NO_EVENT = 0
_CRASH = 1
_GOAL = 2

# Speeds and forces below these are treated as zero (float32 round-off).
_TINY = 1e-12
# Chords per phase on which the obstacle (and goal) touch is tested.
_CHORDS = 4
# integrate_batch gathers 1/_CHUNK_DIVISOR of the batch at a time for the rare work
# (measured on the benchmark's policy: 5% of bodies need the event solve, 15% a
# second phase, <0.5% a third).
_CHUNK_DIVISOR = 16
# Below this batch size integrate_batch is plain vmap (compile time over speed).
_SMALL_BATCH = 128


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


class _Piece(NamedTuple):
    """Carry of the phase loop: state of the body within one control step."""

    px: jax.Array
    py: jax.Array
    vx: jax.Array
    vy: jax.Array
    event: jax.Array
    """_NO_EVENT until a crash (or, with goal_on_path, a goal touch) ends the step."""
    event_time: jax.Array
    """Time simulated so far within the step; frozen at the event time once one happens."""


# A phase with less time left than this (s) does nothing: root-solver round-off.
_MIN_PHASE_TIME = 1e-6


class _PhaseCore(NamedTuple):
    """The cheap part of one phase, computed for every body."""

    ph: motion.Phase
    end: motion.PhaseEnd
    end_pt: motion.PointOnPhase
    needs_events: jax.Array
    """The path may reach a wall or the obstacle (or goal): the exact event solve is needed."""
    active: jax.Array
    """The step still has time left and no event ended it."""


def _phase_core(params: EnvParams, piece: _Piece, force, duration, goal, obstacle, with_events: bool) -> _PhaseCore:
    """Phase constants, its end, and whether anything can happen on the way (one body)."""
    half = params.world_half_size
    px, py, vx, vy = piece.px, piece.py, piece.vx, piece.vy
    fx0, fy0 = force[0], force[1]
    # A wall the body rests against cancels the force component pushing into it.
    fx = jnp.where(((px >= half) & (fx0 > 0)) | ((px <= -half) & (fx0 < 0)), 0.0, fx0)
    fy = jnp.where(((py >= half) & (fy0 > 0)) | ((py <= -half) & (fy0 < 0)), 0.0, fy0)
    time_left = jnp.maximum(duration - piece.event_time, 0.0)
    friction_accel = params.friction_coefficient * params.gravity
    ph = motion.make_phase(px, py, vx, vy, fx, fy, friction_accel, params.mass, params.max_speed)
    end = motion.phase_end(ph, time_left)
    end_pt = motion.point_on(ph, end.q)
    crosses = motion.leaves_world(ph, end.q, half, end_pt)
    if with_events:
        # Every point of a path of length <= L from A to B lies in the ellipse
        # |PA| + |PB| <= L; the speed's maximum is at an end of the phase.
        length = jnp.maximum(ph.s0, jnp.sqrt(end_pt.vx**2 + end_pt.vy**2)) * end_pt.t

        def near(c, radius):
            da = jnp.sqrt((px - c[0]) ** 2 + (py - c[1]) ** 2)
            db = jnp.sqrt((end_pt.px - c[0]) ** 2 + (end_pt.py - c[1]) ** 2)
            return da + db <= length + 2.0 * radius + 1e-6

        close = near(obstacle, params.obstacle_radius)
        if params.goal_on_path:
            close = close | near(goal, params.goal_radius)
        crosses = crosses | close
    active = (time_left > _MIN_PHASE_TIME) & (piece.event == _NO_EVENT)
    # A finished body keeps its state either way. Flagging it (a crashed body still
    # touches the obstacle) sent it, and the padding rows of a gathered pass that copy
    # it, through the costly solve in every later phase for nothing.
    return _PhaseCore(ph, end, end_pt, crosses & active, active)


def _phase_finish(params: EnvParams, piece: _Piece, core: _PhaseCore, goal, obstacle, with_events: bool, exact: bool) -> _Piece:
    """Advance one body to the end of its phase or its first event.

    ``exact=False`` is the fast path for a body whose path can touch nothing
    (``core.needs_events`` False): then it gives the same result as the exact one.
    """
    half = params.world_half_size
    ph, end, end_pt = core.ph, core.end, core.end_pt
    px, py, vx, vy = piece.px, piece.py, piece.vx, piece.vy
    zero_i = jnp.zeros((), jnp.int32)
    if exact:
        q_w, walls = motion.wall_contacts(ph, end.q, half, end_pt)
        q_wx, q_wy, wall_x, wall_y = q_w[0], q_w[1], walls[0], walls[1]
        q_wall = jnp.minimum(q_wx, q_wy)
        at_wall = q_wall < end.q
        q_cut = jnp.where(at_wall, q_wall, end.q)
        last = motion.point_on(ph, q_cut)
        piece_time = jnp.where(at_wall, last.t, end.time)
        qx = jnp.where(q_wx <= q_cut, wall_x, last.px)
        qy = jnp.where(q_wy <= q_cut, wall_y, last.py)
    else:
        last = end_pt
        piece_time = end.time
        qx, qy = last.px, last.py
    # Walls: keep the body inside and drop the velocity component into the wall.
    wvx = jnp.where(qx >= half, jnp.minimum(last.vx, 0.0), jnp.where(qx <= -half, jnp.maximum(last.vx, 0.0), last.vx))
    wvy = jnp.where(qy >= half, jnp.minimum(last.vy, 0.0), jnp.where(qy <= -half, jnp.maximum(last.vy, 0.0), last.vy))
    # Root-solver round-off can leave the speed a hair above the limit (<1e-5 relative).
    scale = jnp.minimum(1.0, params.max_speed / jnp.maximum(jnp.sqrt(wvx * wvx + wvy * wvy), 1e-30))
    wvx, wvy = wvx * scale, wvy * scale
    qx = jnp.clip(qx, -half, half)
    qy = jnp.clip(qy, -half, half)
    t_new = piece.event_time + piece_time
    event = zero_i
    if with_events and exact:
        # Chords for the obstacle test: points equally spaced in the time-like
        # parameter w up to the cut. The first chord that touches the obstacle (or
        # goal) ends the step there.
        n = _CHORDS
        w_cut = motion.to_warped(ph, q_cut)
        # A Python loop, not a vmap over the fractions: slicing an inner batch axis
        # made XLA's CPU code ~10x slower here.
        pts = [motion.point_on(ph, motion.from_warped(ph, w_cut * (j / n))) for j in range(1, n)] + [last]
        hit_code = zero_i
        hit_x, hit_y, hit_vx, hit_vy, hit_t = px, py, vx, vy, piece.event_time
        x0, y0, u0, w0, t0 = px, py, vx, vy, jnp.zeros_like(px)
        found = jnp.zeros((), bool)
        for pt in pts:
            t1 = jnp.minimum(pt.t, piece_time)
            dx, dy = pt.px - x0, pt.py - y0
            s_crash = _first_touch(x0, y0, dx, dy, obstacle[0], obstacle[1], params.obstacle_radius)
            if params.goal_on_path:
                s_goal = _first_touch(x0, y0, dx, dy, goal[0], goal[1], params.goal_radius)
            else:
                s_goal = jnp.full_like(s_crash, 2.0)
            s_ev = jnp.minimum(s_crash, s_goal)
            new_hit = ~found & (s_ev <= 1.0)
            # The earlier touch along the path wins; on a tie the crash does.
            code = jnp.where(s_crash <= s_goal, _CRASH, _GOAL).astype(jnp.int32)
            hit_code = jnp.where(new_hit, code, hit_code)
            hit_x = jnp.where(new_hit, x0 + s_ev * dx, hit_x)
            hit_y = jnp.where(new_hit, y0 + s_ev * dy, hit_y)
            hit_vx = jnp.where(new_hit, u0 + s_ev * (pt.vx - u0), hit_vx)
            hit_vy = jnp.where(new_hit, w0 + s_ev * (pt.vy - w0), hit_vy)
            hit_t = jnp.where(new_hit, piece.event_time + t0 + s_ev * (t1 - t0), hit_t)
            found = found | new_hit
            x0, y0, u0, w0, t0 = pt.px, pt.py, pt.vx, pt.vy, t1
        event = jnp.where(found, hit_code, zero_i)
        qx = jnp.where(found, jnp.clip(hit_x, -half, half), qx)
        qy = jnp.where(found, jnp.clip(hit_y, -half, half), qy)
        wvx = jnp.where(found, hit_vx, wvx)
        wvy = jnp.where(found, hit_vy, wvy)
        t_new = jnp.where(found, hit_t, t_new)
    # A finished step (no time left, or an event ended it) leaves the body as it was.
    keep = ~core.active
    return _Piece(
        jnp.where(keep, px, qx),
        jnp.where(keep, py, qy),
        jnp.where(keep, vx, wvx),
        jnp.where(keep, vy, wvy),
        jnp.where(keep, piece.event, event),
        jnp.where(keep, piece.event_time, t_new),
    )


def _phase(params: EnvParams, piece: _Piece, force, duration, goal, obstacle, with_events: bool) -> _Piece:
    """One phase of one body: the fast path, or the exact event solve where it is needed."""
    core = _phase_core(params, piece, force, duration, goal, obstacle, with_events)
    fast = _phase_finish(params, piece, core, goal, obstacle, with_events, exact=False)
    full = _phase_finish(params, piece, core, goal, obstacle, with_events, exact=True)
    return jax.tree.map(lambda f, e: jnp.where(core.needs_events, e, f), fast, full)


def _start_piece(pos, vel, duration) -> _Piece:
    return _Piece(pos[0], pos[1], vel[0], vel[1], jnp.zeros((), jnp.int32), jnp.zeros_like(duration))


def _integrate(params: EnvParams, pos, vel, force, duration, goal, obstacle, with_events: bool):
    """Run one control step as a sequence of exactly solved phases (``seac_jax.motion``).

    Each phase advances the body to the end of its current motion (time up, stop,
    onset of the speed limit) or to the first wall contact, whichever comes first, so
    ``params.substeps`` bounds the number of such events per step. The obstacle (and,
    with ``goal_on_path``, the goal) is tested on chords between points of the exact
    path equally spaced in time-like steps; a touch ends the step there.
    """
    piece = _start_piece(pos, vel, duration)
    return jax.lax.fori_loop(0, params.substeps, lambda _, pc: _phase(params, pc, force, duration, goal, obstacle, with_events), piece)


def _take(tree, idx):
    return jax.tree.map(lambda a: jnp.take(a, idx, axis=0, mode="clip"), tree)


def _put(tree, idx, values):
    return jax.tree.map(lambda a, v: a.at[idx].set(v, mode="drop"), tree, values)


def _over_flagged(flags, chunk: int, update, carry):
    """Apply ``update(carry, idx)`` to the flagged rows, ``chunk`` indices at a time.

    ``idx`` lists flagged rows, padded with the out-of-range index ``len(flags)`` (reads
    of it are clipped, writes dropped). One pass when at most ``chunk`` are flagged.
    """
    n = flags.shape[0]

    def body(state):
        flags, carry = state
        idx = jnp.nonzero(flags, size=chunk, fill_value=n)[0]
        return flags.at[idx].set(False, mode="drop"), update(carry, idx)

    return jax.lax.while_loop(lambda state: jnp.any(state[0]), body, (flags, carry))[1]


def _phase_batch(params: EnvParams, piece: _Piece, force, duration, goal, obstacle, with_events: bool) -> _Piece:
    """``jax.vmap(_phase)``: the fast path for all rows, the exact event solve only where needed."""
    n = force.shape[0]
    core = jax.vmap(lambda p, f, d, g, o: _phase_core(params, p, f, d, g, o, with_events))(piece, force, duration, goal, obstacle)
    fast = jax.vmap(lambda p, c, g, o: _phase_finish(params, p, c, g, o, with_events, exact=False))(piece, core, goal, obstacle)
    exact_fn = jax.vmap(lambda p, c, g, o: _phase_finish(params, p, c, g, o, with_events, exact=True))

    def exact_rows(out, idx):
        return _put(out, idx, exact_fn(_take(piece, idx), _take(core, idx), _take(goal, idx), _take(obstacle, idx)))

    return _over_flagged(core.needs_events, max(1, n // _CHUNK_DIVISOR), exact_rows, fast)


def integrate_batch(params: EnvParams, pos, vel, force, duration, goal, obstacle, with_events: bool = True) -> _Piece:
    """``jax.vmap(_integrate)`` over a batch, doing the costly work only where it is needed.

    XLA on CPU computes every branch for every element, so the exact event solve (wall
    contacts, obstacle chords) and the phases after the first would cost all bodies
    what only a few need. Here the first phase's fast path runs for all; the bodies
    whose path may touch something, and later the bodies that still have time left,
    are gathered (1/16 of the batch at a time) and only they run the rest. Each
    body's arithmetic is that of ``_integrate`` (XLA may round the separately compiled
    code differently, ~1e-6). Batches under 128 bodies are plain vmap (the gathered path
    is faster from ~32 bodies on, but compiles ~5 s longer).
    """
    n = pos.shape[0]
    if n < _SMALL_BATCH:
        # Few bodies: one copy of the phase code compiles ~5 s faster (tests, small runs).
        return jax.vmap(lambda p, v, f, d, g, o: _integrate(params, p, v, f, d, g, o, with_events))(pos, vel, force, duration, goal, obstacle)
    m = max(1, n // _CHUNK_DIVISOR)
    piece = jax.vmap(_start_piece)(pos, vel, duration)
    piece = _phase_batch(params, piece, force, duration, goal, obstacle, with_events)

    def phase_rows(piece, idx):
        sub = _phase_batch(params, _take(piece, idx), _take(force, idx), _take(duration, idx), _take(goal, idx), _take(obstacle, idx), with_events)
        return _put(piece, idx, sub)

    def later_phase(_, piece):
        active = (duration - piece.event_time > _MIN_PHASE_TIME) & (piece.event == _NO_EVENT)
        return _over_flagged(active, m, phase_rows, piece)

    piece = jax.lax.fori_loop(0, params.substeps - 1, later_phase, piece)
    return piece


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


def _outcome(params: EnvParams, out: _Piece, duration, goal) -> StepOutcome:
    """Turn the end of the phase loop into a StepOutcome (goal test included)."""
    new_pos = jnp.stack([out.px, out.py])
    crashed = out.event == _CRASH
    on_goal = jnp.sum((new_pos - goal) ** 2) <= params.goal_radius**2
    if params.goal_on_path:
        reached = out.event == _GOAL
    else:
        reached = on_goal & ~crashed
    elapsed = jnp.where(out.event != _NO_EVENT, out.event_time, duration)
    return StepOutcome(new_pos, jnp.stack([out.vx, out.vy]), elapsed, crashed, reached)


def simulate_step(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """One control step with the swept crash test (and goal test) applied."""
    out = _integrate(params, pos, vel, force, duration, goal, obstacle, with_events=True)
    return _outcome(params, out, duration, goal)


def simulate_step_batch(params: EnvParams, pos, vel, force, duration, goal, obstacle) -> StepOutcome:
    """``jax.vmap(simulate_step)`` for a batch, computed by ``integrate_batch`` (same result)."""
    out = integrate_batch(params, pos, vel, force, duration, goal, obstacle, with_events=True)
    return jax.vmap(lambda o, d, g: _outcome(params, o, d, g))(out, duration, goal)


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
        s: EnvState = state.pipeline_state
        duration, force = self.action_to_command(action)
        out = simulate_step(self.params, s.pos, s.vel, force, duration, s.goal, s.obstacle)
        return self._after_step(state, duration, force, out)

    def step_batch(self, states: State, actions: jax.Array) -> State:
        """``jax.vmap(self.step)`` over a batch, with the physics of ``simulate_step_batch``."""
        s: EnvState = states.pipeline_state
        duration, force = jax.vmap(self.action_to_command)(actions)
        out = simulate_step_batch(self.params, s.pos, s.vel, force, duration, s.goal, s.obstacle)
        return jax.vmap(self._after_step)(states, duration, force, out)

    def _after_step(self, state: State, duration, force, out: StepOutcome) -> State:
        """Rewards, termination and the next state of one task from what the action did."""
        p = self.params
        s: EnvState = state.pipeline_state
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
    every env pays for it every step. Here only the finished envs are reset, gathered
    ``max_resets`` at a time (default 1/32 of the batch; more passes when more finished).
    The physics is ``env.step_batch``. The result equals
    ``jax.vmap(auto_reset_step, in_axes=(None, 0, 0))`` exactly: each finished env's new
    task comes from its own key either way.
    """
    n = states.done.shape[0]
    m = max(1, n // 32) if max_resets is None else max(1, min(int(max_resets), n))
    nxt = env.step_batch(states.replace(done=jnp.zeros_like(states.done)), actions)
    finished = nxt.done > 0.5
    ps: EnvState = nxt.pipeline_state

    def reset_rows(carry, idx):
        new_ps, obs = carry
        fresh = jax.vmap(env.reset)(jnp.take(ps.key, idx, axis=0, mode="clip"))
        return _put(new_ps, idx, fresh.pipeline_state), obs.at[idx].set(fresh.obs, mode="drop")

    new_ps, obs = _over_flagged(finished, m, reset_rows, (ps, nxt.obs))
    info = {**nxt.info, "final_obs": nxt.obs}
    return nxt.replace(pipeline_state=new_ps, obs=obs, info=info)

"""Walls of the square world [-L, L]^2: every way they act on a phase, in one place.

A wall (1) cancels the force component pushing into it while the body rests against
it (``wall_held_force``), (2) ends a phase where the path first reaches it
(``leaves_world`` says whether it can, ``cut_at_wall`` where it does), and (3) drops the
velocity component into it and keeps the body inside (``wall_velocity``,
``into_world``). The phase loop (``seac_jax.physics.phases``) calls these; one body
(scalars) each.

Contacts are exact: the velocity component along an axis changes sign at most once per
phase (ARC: a quadratic in exp(a sigma) whose discriminant reduces to sin^2 theta0; SAT: a
quadratic in u) and that moment has a closed form (``axis_turning_point``), so the first
crossing is bracketed on a stretch where the path is monotone along that axis, and
safeguarded Newton steps find it.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.physics.brackets import bracketed_step
from seac_jax.physics.motion import ARC, NO_FORCE, REST_SPEED, SAT, Phase, PhaseEnd, PointOnPhase, point_on
from seac_jax.trace_cache import trace_cache

# Round-off margin (m) before a position counts as beyond a wall.
WALL_MARGIN = 1e-6
# Iterations of the wall-contact Newton steps (checked in tests/test_physics_motion.py).
WALL_ITERS = 8


def axis_turning_point(ph: Phase, gi, ei, q_end):
    """Parameter in (0, q_end) where the velocity along axis (gi, ei) changes sign, else q_end."""
    a = jnp.maximum(ph.a, 1e-12)
    sgn = jnp.where(gi >= 0.0, 1.0, -1.0)
    abs_g = jnp.maximum(jnp.abs(gi), 1e-12)
    # ARC: v_axis = 0 where exp(a sigma) = sin0 (1 - sgn e) / (2 alpha |g|).
    y = ph.sin0 * (1.0 - sgn * ei) / jnp.maximum(2.0 * ph.alpha * abs_g, 1e-30)
    q_arc = jnp.log(jnp.maximum(y, 1e-30)) / a
    ok_arc = (ph.sin0 > 0.0) & (y > 1.0) & (ph.a > NO_FORCE / 1e3)
    # SAT: v_axis = 0 where u = (e + sgn) / g, reached at tau = vmax/a * log(u0 / u).
    u_star = (ei + sgn) / jnp.where(jnp.abs(gi) > 1e-12, gi, 1e-12)
    q_sat = ph.vmax / a * jnp.log(jnp.maximum(ph.u0, 1e-30) / jnp.maximum(u_star, 1e-30))
    ok_sat = (u_star > 0.0) & (u_star < ph.u0)
    q = jnp.where(ph.kind == ARC, jnp.where(ok_arc, q_arc, q_end), jnp.where(ph.kind == SAT, jnp.where(ok_sat, q_sat, q_end), q_end))
    return jnp.where((q > 0.0) & (q < q_end), q, q_end)


def _axis_accel(ph: Phase, pt: PointOnPhase, n):
    """Acceleration along the unit axis n = (1, 0) or (0, 1) at a point of the phase."""
    speed = jnp.sqrt(pt.vx * pt.vx + pt.vy * pt.vy)
    gi = n[0] * ph.gx + n[1] * ph.gy
    v_axis = n[0] * pt.vx + n[1] * pt.vy
    inv_s = 1.0 / jnp.maximum(speed, REST_SPEED)
    arc = ph.a * gi - ph.k * v_axis * inv_s
    # At the limit only the force across the velocity acts (it turns the velocity).
    along = (ph.gx * pt.vx + ph.gy * pt.vy) * inv_s
    sat = ph.a * (gi - along * v_axis * inv_s)
    return jnp.where(ph.kind == ARC, arc, jnp.where(ph.kind == SAT, sat, ph.a_line * gi))


def _axis(pt: PointOnPhase, n):
    """(position, velocity) along the unit axis n = (1, 0) or (0, 1)."""
    return n[0] * pt.px + n[1] * pt.py, n[0] * pt.vx + n[1] * pt.vy


# The two axes as unit vectors: the axis code takes them as data.
_AXES = ((1.0, 0.0), (0.0, 1.0))


def _axes():
    """The unit axes x and y as rows of a (2, 2) array."""
    return jnp.asarray(_AXES, jnp.float32)


@trace_cache
def _axis_exit(ph: Phase, q_end, half, end: PointOnPhase, n):
    """Where the path along axis n turns and ends, and whether either point is beyond a wall.

    Returns (q_turn, x_turn, x_end, out_turn, out_end). The axis velocity changes sign
    at most once, so the path along n is monotone on [0, q_turn] and [q_turn, q_end]:
    it leaves the world iff one of these two points does.
    """
    gi, ei = n[0] * ph.gx + n[1] * ph.gy, n[0] * ph.ex + n[1] * ph.ey
    q_turn = axis_turning_point(ph, gi, ei, q_end)
    x_turn, _ = _axis(point_on(ph, q_turn), n)
    x_end, _ = _axis(end, n)
    # A body resting on or sliding along a wall is not leaving it (round-off margin).
    out_turn = jnp.abs(x_turn) > half + WALL_MARGIN
    out_end = jnp.abs(x_end) > half + WALL_MARGIN
    return q_turn, x_turn, x_end, out_turn, out_end


def leaves_world(ph: Phase, q_end, half, end: PointOnPhase):
    """Whether the path over (0, q_end] leaves [-half, half]^2 (``end`` is the point at q_end)."""
    axes = _axes()
    return _leaves_along(ph, q_end, half, end, axes[0]) | _leaves_along(ph, q_end, half, end, axes[1])


def _leaves_along(ph: Phase, q_end, half, end: PointOnPhase, n):
    """Whether the path over (0, q_end] goes beyond a wall along the unit axis n."""
    *_, out_turn, out_end = _axis_exit(ph, q_end, half, end, n)
    return out_turn | out_end


def wall_contact(ph: Phase, q_end, half, axis: int, end: PointOnPhase):
    """First parameter in (0, q_end] where the path leaves [-half, half] along axis 0/1, else inf.

    ``end`` is the point at q_end. The axis velocity changes sign at most once per phase
    (closed form, ``axis_turning_point``), so the first crossing is bracketed on a
    monotone stretch; a constant-acceleration prediction starts safeguarded Newton steps.
    Returns (q, wall position).
    """
    return _wall_contact(ph, q_end, half, _axes()[axis], end)


@trace_cache
def _wall_contact(ph: Phase, q_end, half, n, end: PointOnPhase):
    """``wall_contact`` along the unit axis n."""
    q_turn, x_turn, x_end, out_turn, out_end = _axis_exit(ph, q_end, half, end, n)
    # The path is monotone along the axis on [0, q_turn] and on [q_turn, q_end].
    lo = jnp.where(out_turn, 0.0, q_turn)
    hi = jnp.where(out_turn, q_turn, q_end)
    x_hi = jnp.where(out_turn, x_turn, x_end)
    crosses = out_turn | out_end
    wall = jnp.where(x_hi > 0.0, half, -half)
    side = jnp.where(wall > 0.0, 1.0, -1.0)
    # Start from the contact time predicted by the quadratic (constant acceleration)
    # model at the bracket's inner end, then Newton steps kept inside the shrinking
    # bracket.
    start = point_on(ph, lo)
    x0, v0 = _axis(start, n)
    acc0 = _axis_accel(ph, start, n)
    dist = (wall - x0) * side
    vel = v0 * side
    acc = acc0 * side
    disc = vel * vel + 2.0 * acc * dist
    reach = 2.0 * dist / jnp.maximum(vel + jnp.sqrt(jnp.maximum(disc, 0.0)), 1e-12)
    tau = jnp.where(disc >= 0.0, reach, -vel / jnp.where(acc != 0.0, acc, -1e-12))
    q = jnp.clip(lo + tau / jnp.maximum(start.dt_dq, 1e-30), lo, hi)
    def newton(_, carry):
        q, lo, hi = carry
        pt = point_on(ph, q)
        x, v = _axis(pt, n)
        g = (x - wall) * side  # > 0 outside
        hi = jnp.where(g >= 0.0, q, hi)
        lo = jnp.where(g < 0.0, q, lo)
        slope = v * pt.dt_dq
        new = q - (x - wall) / jnp.where(jnp.abs(slope) > 1e-20, slope, 1e-20)
        return jnp.where(g == 0.0, q, bracketed_step(q, new, lo, hi)), lo, hi

    q, _, _ = jax.lax.fori_loop(0, WALL_ITERS, newton, (q, lo, hi))
    # The caller puts the body exactly on the wall at this parameter.
    return jnp.where(crosses, q, jnp.inf), wall


class WallCut(NamedTuple):
    """A phase cut at its first wall contact (or left whole): where it now ends."""

    q: jax.Array
    """Phase parameter of the end: the first contact, or the phase's own end."""
    point: PointOnPhase
    """The body's state at ``q``."""
    time: jax.Array
    """Time the cut phase lasts, s."""
    px: jax.Array
    """End position, put exactly on the wall along an axis whose contact ends the phase."""
    py: jax.Array


def cut_at_wall(ph: Phase, end: PhaseEnd, end_pt: PointOnPhase, half) -> WallCut:
    """End the phase at its first wall contact along either axis, if it has one."""
    axes = _axes()
    (q_wx, wall_x), (q_wy, wall_y) = (_wall_contact(ph, end.q, half, axes[i], end_pt) for i in (0, 1))
    q_wall = jnp.minimum(q_wx, q_wy)
    at_wall = q_wall < end.q
    q_cut = jnp.where(at_wall, q_wall, end.q)
    last = point_on(ph, q_cut)
    # Both axes can reach their walls at the same parameter (a corner).
    qx = jnp.where(q_wx <= q_cut, wall_x, last.px)
    qy = jnp.where(q_wy <= q_cut, wall_y, last.py)
    return WallCut(q_cut, last, jnp.where(at_wall, last.t, end.time), qx, qy)


def wall_held_force(px, py, fx, fy, half):
    """The force left once a wall the body rests against cancels the component pushing into it."""
    fx = jnp.where(((px >= half) & (fx > 0)) | ((px <= -half) & (fx < 0)), 0.0, fx)
    fy = jnp.where(((py >= half) & (fy > 0)) | ((py <= -half) & (fy < 0)), 0.0, fy)
    return fx, fy


def wall_velocity(px, py, vx, vy, half):
    """The velocity with its component into a wall the body is on (or beyond) dropped."""
    vx = jnp.where(px >= half, jnp.minimum(vx, 0.0), jnp.where(px <= -half, jnp.maximum(vx, 0.0), vx))
    vy = jnp.where(py >= half, jnp.minimum(vy, 0.0), jnp.where(py <= -half, jnp.maximum(vy, 0.0), vy))
    return vx, vy


def into_world(px, py, half):
    """The position clipped into [-half, half]^2 (round-off past a wall, a touch point)."""
    return jnp.clip(px, -half, half), jnp.clip(py, -half, half)

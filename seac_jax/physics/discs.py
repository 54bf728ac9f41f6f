"""The round obstacle and goal along a phase: the cheap "can it touch?" bound and the exact first touch.

A crash is decided on the swept path, not at the end point. Every point of a path of
length <= L from A to B lies in the ellipse |PA| + |PB| <= L, so a disc of radius r can
only be touched if |Ac| + |Bc| <= L + 2r. ``may_touch`` applies that bound to the whole
phase; ``first_disc_touch`` cuts the phase into ``PIECES`` stretches, applies the bound to
each, and in the stretches that pass, in order, intersects chords of the exact path with
the disc. The path strays from a chord dt long by at most max|p''| dt^2 / 8, and
|p''| <= |F|/m + mu g, so chords short enough decide a touch to within ``CHORD_STRAY``;
Newton steps on the closed form then put the touch on the path itself. One body
(scalars) each.

The ellipse bound holds on every stretch because the speed on a phase is at its largest
at an end of any stretch of it: constant in SAT, monotone in LINE, and in ARC
s(sigma) = s0 (alpha e^{(a-k) sigma} + beta e^{-(a+k) sigma}), a sum of exponentials,
convex in sigma (and t grows with sigma).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.env_params import EnvParams
from seac_jax.physics import motion
from seac_jax.physics.brackets import bracketed_step
from seac_jax.physics.motion import Phase, PointOnPhase
from seac_jax.trace_cache import trace_cache


# Event codes inside one control step.
NO_EVENT = 0
CRASH = 1
GOAL = 2

# Stretches of a phase on which the ellipse bound is applied (at most 31: a bit mask).
PIECES = 16
# Farthest the path may stray from a chord, m: the path strays from a chord dt long by at
# most |p''| dt^2 / 8 <= (|F|/m + mu g) dt^2 / 8, so chords are made short enough for this
# (8 ms at the env's largest force, 8.8 m/s^2).
CHORD_STRAY = 7e-5
# Newton steps that take the chord's touch onto the path.
REFINE_ITERS = 4
# Round-off margin (m) of the ellipse bounds.
_MARGIN = 1e-6
# Speeds and forces below these are treated as zero (float32 round-off).
_TINY = 1e-12


def _ellipse_near(ax, ay, bx, by, length, c, radius):
    """Whether a path of length <= ``length`` from A to B can come within ``radius`` of c."""
    da = jnp.sqrt((ax - c[0]) ** 2 + (ay - c[1]) ** 2)
    db = jnp.sqrt((bx - c[0]) ** 2 + (by - c[1]) ** 2)
    return da + db <= length + 2.0 * radius + _MARGIN


def _speed(pt: PointOnPhase):
    """|v| at a point of a phase."""
    return jnp.sqrt(pt.vx * pt.vx + pt.vy * pt.vy)


def may_touch(params: EnvParams, ph: Phase, end_pt: PointOnPhase, goal, obstacle):
    """Whether the phase's path may touch the obstacle (or, with goal_on_path, the goal)."""
    length = jnp.maximum(ph.s0, _speed(end_pt)) * end_pt.t
    close = _ellipse_near(ph.px, ph.py, end_pt.px, end_pt.py, length, obstacle, params.obstacle_radius)
    if params.goal_on_path:
        close = close | _ellipse_near(ph.px, ph.py, end_pt.px, end_pt.py, length, goal, params.goal_radius)
    return close


class DiscTouch(NamedTuple):
    """The first touch of a disc along a phase: whether there is one, which, where and when."""

    found: jax.Array
    code: jax.Array
    """CRASH or GOAL (meaningful where ``found``)."""
    px: jax.Array
    py: jax.Array
    vx: jax.Array
    vy: jax.Array
    time: jax.Array
    """Time within the control step, s (the phase began at ``time0``)."""


def _gap(pt: PointOnPhase, c, radius):
    """|p - c|^2 - r^2: negative inside the disc."""
    dx, dy = pt.px - c[0], pt.py - c[1]
    return dx * dx + dy * dy - radius * radius


def _pick(flag, new, old):
    """``new`` where ``flag``, else ``old``, leaf by leaf."""
    return jax.tree.map(lambda x, y: jnp.where(flag, x, y), new, old)


@trace_cache
def _at_time(ph: Phase, t):
    """(q, point) at time t since the phase began."""
    q = motion.param_at_time(ph, t)
    return q, motion.point_on(ph, q)


def _chord_touch(a: PointOnPhase, b: PointOnPhase, c, radius):
    """Fraction in [0, 1] of the chord a -> b where it first enters the disc, else 2."""
    ex, ey = a.px - c[0], a.py - c[1]
    dx, dy = b.px - a.px, b.py - a.py
    aa = dx * dx + dy * dy
    half_b = ex * dx + ey * dy
    cc = ex * ex + ey * ey - radius * radius
    disc = half_b * half_b - aa * cc
    # Stable smaller root: s = c / (-half_b + sqrt(disc)) for an approaching chord.
    s = cc / jnp.maximum(-half_b + jnp.sqrt(jnp.maximum(disc, 0.0)), _TINY)
    hit = (disc >= 0.0) & (half_b < 0.0) & (s <= 1.0)
    return jnp.where(cc <= 0.0, 0.0, jnp.where(hit, s, 2.0))


def _time_of(ph: Phase, q):
    """Time at parameter q of the phase."""
    t, _, _, _ = motion.arc_time_speed(ph, q)
    return jnp.where(ph.kind == motion.ARC, t, q)


def _piece_end(ph: Phase, w_cut, q_cut, duration, j):
    """Phase parameter where the j-th of ``PIECES`` stretches ends (j = -1: the start).

    The stretches are about equal in time: the time-like parameter's point, moved by one
    Newton step on t(sigma). Any cut would do for the ellipse bound; even ones keep the
    chords per stretch few.
    """
    frac = (j + 1).astype(duration.dtype) / PIECES
    q = motion.from_warped(ph, w_cut * frac)
    t, s, _, _ = motion.arc_time_speed(ph, q)
    q = jnp.clip(q + (frac * duration - t) / jnp.maximum(s, 1e-30), 0.0, q_cut)
    q = jnp.where(ph.kind == motion.ARC, q, frac * duration)
    return jnp.where(j + 1 >= PIECES, q_cut, q)


def _candidate_pieces(ph: Phase, w_cut, q_cut, duration, c, radius, near):
    """Bit j set where the j-th stretch (``_piece_end``) passes the ellipse bound; none
    where the whole phase is not ``near`` (then, batched, the loop may not run at all)."""

    def body(carry):
        j, mask, ax, ay, sa, ta = carry
        b = motion.point_on(ph, _piece_end(ph, w_cut, q_cut, duration, j))
        sb = _speed(b)
        hit = _ellipse_near(ax, ay, b.px, b.py, jnp.maximum(sa, sb) * (b.t - ta), c, radius)
        mask = mask | jnp.where(hit, jnp.left_shift(jnp.int32(1), j), 0)
        return j + 1, mask, b.px, b.py, sb, b.t

    def more(carry):
        return near & (carry[0] < PIECES)

    start = (jnp.int32(0), jnp.int32(0), ph.px, ph.py, ph.s0, jnp.zeros_like(ph.px))
    return jax.lax.while_loop(more, body, start)[1]


def _first_chord(ph: Phase, t0, t1, c, radius):
    """The first chord over [t0, t1] that enters the disc, the chords equal in time and short
    enough that the path stays within ``CHORD_STRAY`` of them.

    Returns (found, q before, q after, fraction along the chord).
    """
    longest = jnp.sqrt(8.0 * CHORD_STRAY / jnp.maximum(ph.a + ph.k, 1e-6))
    count = jnp.maximum(jnp.ceil((t1 - t0) / longest), 1.0)
    dt = (t1 - t0) / count

    def body(carry):
        i, found, qa, a, q_lo, q_hi, frac = carry
        qb, b = _at_time(ph, t0 + dt * (i + 1.0))
        s = _chord_touch(a, b, c, radius)
        new = ~found & (s <= 1.0)
        q_lo, q_hi, frac = jnp.where(new, qa, q_lo), jnp.where(new, qb, q_hi), jnp.where(new, s, frac)
        return i + 1.0, found | new, qb, b, q_lo, q_hi, frac

    def more(carry):
        return (carry[0] < count) & ~carry[1]

    qa, a = _at_time(ph, t0)
    zero = jnp.zeros_like(t0)
    carry = (zero, jnp.zeros((), bool), qa, a, zero, zero, zero)
    _, found, _, _, q_lo, q_hi, frac = jax.lax.while_loop(more, body, carry)
    return found, q_lo, q_hi, frac


def _refine(ph: Phase, q_lo, q_hi, frac, c, radius, found) -> PointOnPhase:
    """The path's own first touch near the chord's: Newton steps on |p - c|^2 - r^2 in [q_lo, q_hi].

    The path is outside at q_lo; the steps stay in the bracket (halving it where a step
    would leave), and the iterate closest to the circle is returned. Nothing is solved
    where no chord was ``found`` (batched, the loop may not run at all).
    """

    def body(carry):
        i, lo, hi, q, best, g_best = carry
        pt = motion.point_on(ph, q)
        g = _gap(pt, c, radius)
        better = jnp.abs(g) < g_best
        best, g_best = _pick(better, pt, best), jnp.where(better, jnp.abs(g), g_best)
        lo, hi = jnp.where(g > 0.0, q, lo), jnp.where(g > 0.0, hi, q)
        slope = 2.0 * ((pt.px - c[0]) * pt.vx + (pt.py - c[1]) * pt.vy) * pt.dt_dq
        new = q - g / jnp.where(slope < 0.0, slope, -1e-30)
        return i + 1, lo, hi, bracketed_step(q, new, lo, hi), best, g_best

    def more(carry):
        return found & (carry[0] < REFINE_ITERS)

    q0 = q_lo + frac * (q_hi - q_lo)
    start = motion.point_on(ph, q0)
    carry = (jnp.int32(0), q_lo, q_hi, q0, start, jnp.full_like(q0, jnp.inf))
    return jax.lax.while_loop(more, body, carry)[4]


def _disc_touch(ph: Phase, start: PointOnPhase, last: PointOnPhase, w_cut, q_cut, duration, c, radius):
    """The first touch of the disc (c, radius) within ``duration`` of the phase: (found, point).

    ``start`` and ``last`` are the body at the phase's start and at q_cut. The stretches
    that pass the ellipse bound are searched, in order, chord by chord, until one holds a
    touch.
    """
    starts_inside = _gap(start, c, radius) <= 0.0
    near = _ellipse_near(start.px, start.py, last.px, last.py, jnp.maximum(ph.s0, _speed(last)) * last.t, c, radius)
    mask = _candidate_pieces(ph, w_cut, q_cut, duration, c, radius, near & ~starts_inside)

    def body(carry):
        mask, _, q_lo, q_hi, frac = carry
        j = 31 - jax.lax.clz(mask & -mask)  # the earliest candidate
        t0 = jnp.where(j > 0, _time_of(ph, _piece_end(ph, w_cut, q_cut, duration, j - 1)), 0.0)
        t1 = _time_of(ph, _piece_end(ph, w_cut, q_cut, duration, j))
        found, q_lo, q_hi, frac = _first_chord(ph, t0, jnp.minimum(t1, duration), c, radius)
        return mask & (mask - 1), found, q_lo, q_hi, frac

    def more(carry):
        return (carry[0] != 0) & ~carry[1]

    zero = jnp.zeros_like(duration)
    _, found, q_lo, q_hi, frac = jax.lax.while_loop(more, body, (mask, jnp.zeros((), bool), zero, zero, zero))
    hit = _pick(found, _refine(ph, q_lo, q_hi, frac, c, radius, found), start)
    return found | starts_inside, hit


def first_disc_touch(params: EnvParams, ph: Phase, start, time0, q_cut, last: PointOnPhase, phase_time, goal, obstacle) -> DiscTouch:
    """The first touch of the obstacle (or goal) on the phase, up to ``q_cut``, solved exactly.

    ``start`` is (px, py, vx, vy) at the phase's start, ``time0`` the step's time there,
    ``last`` the point at ``q_cut`` and ``phase_time`` its time since the phase began. The
    body stops at the touch point with the velocity it has there.
    """
    px, py, vx, vy = start
    begin = PointOnPhase(px, py, vx, vy, jnp.zeros_like(px), jnp.ones_like(px))
    w_cut = motion.to_warped(ph, q_cut)
    crash, crash_pt = _disc_touch(ph, begin, last, w_cut, q_cut, phase_time, obstacle, params.obstacle_radius)
    found, code, pt = crash, jnp.where(crash, CRASH, NO_EVENT).astype(jnp.int32), crash_pt
    if params.goal_on_path:
        goal_hit, goal_pt = _disc_touch(ph, begin, last, w_cut, q_cut, phase_time, goal, params.goal_radius)
        # The earlier touch along the path wins; on a tie the crash does.
        goal_first = goal_hit & (~crash | (goal_pt.t < crash_pt.t))
        found = crash | goal_hit
        code = jnp.where(goal_first, GOAL, code).astype(jnp.int32)
        pt = jax.tree.map(lambda g, o: jnp.where(goal_first, g, o), goal_pt, crash_pt)
    t_hit = time0 + jnp.minimum(pt.t, phase_time)
    return DiscTouch(
        found,
        code,
        jnp.where(found, pt.px, px),
        jnp.where(found, pt.py, py),
        jnp.where(found, pt.vx, vx),
        jnp.where(found, pt.vy, vy),
        jnp.where(found, t_hit, time0),
    )

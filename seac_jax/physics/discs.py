"""The round obstacle and goal along a phase: the cheap "can it touch?" bound and the chord test.

A crash is decided on the swept path, not at the end point: a body can only touch a disc
if the disc meets the ellipse |PA| + |PB| <= L around the phase's ends A, B (L bounds
the path length), and only such bodies run the chord test, which samples the exact path
at ``CHORDS`` points and intersects each chord with the disc. One body (scalars) each.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.env_params import EnvParams
from seac_jax.physics import motion
from seac_jax.physics.motion import Phase, PointOnPhase


# Event codes inside one control step.
NO_EVENT = 0
CRASH = 1
GOAL = 2

# Chords per phase on which the obstacle (and goal) touch is tested.
CHORDS = 4
# Speeds and forces below these are treated as zero (float32 round-off).
_TINY = 1e-12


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


def may_touch(params: EnvParams, ph: Phase, end_pt: PointOnPhase, goal, obstacle):
    """Whether the phase's path may touch the obstacle (or, with goal_on_path, the goal)."""
    px, py = ph.px, ph.py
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


def first_disc_touch(params: EnvParams, ph: Phase, start, time0, q_cut, last: PointOnPhase, phase_time, goal, obstacle) -> DiscTouch:
    """The first chord of the phase, up to ``q_cut``, that touches the obstacle (or goal).

    ``start`` is (px, py, vx, vy) at the phase's start, ``time0`` the step's time there,
    ``last`` the point at ``q_cut`` and ``phase_time`` its time since the phase began.
    The touch point, velocity and time are interpolated along the chord.
    """
    px, py, vx, vy = start
    zero_i = jnp.zeros((), jnp.int32)
    # Chords for the obstacle test: points equally spaced in the time-like
    # parameter w up to the cut. The first chord that touches the obstacle (or
    # goal) ends the step there.
    n = CHORDS
    w_cut = motion.to_warped(ph, q_cut)
    # A Python loop, not a vmap over the fractions: slicing an inner batch axis
    # made XLA's CPU code ~10x slower here.
    pts = [motion.point_on(ph, motion.from_warped(ph, w_cut * (j / n))) for j in range(1, n)] + [last]
    hit_code = zero_i
    hit_x, hit_y, hit_vx, hit_vy, hit_t = px, py, vx, vy, time0
    x0, y0, u0, w0, t0 = px, py, vx, vy, jnp.zeros_like(px)
    found = jnp.zeros((), bool)
    for pt in pts:
        t1 = jnp.minimum(pt.t, phase_time)
        dx, dy = pt.px - x0, pt.py - y0
        s_crash = _first_touch(x0, y0, dx, dy, obstacle[0], obstacle[1], params.obstacle_radius)
        if params.goal_on_path:
            s_goal = _first_touch(x0, y0, dx, dy, goal[0], goal[1], params.goal_radius)
        else:
            s_goal = jnp.full_like(s_crash, 2.0)
        s_ev = jnp.minimum(s_crash, s_goal)
        new_hit = ~found & (s_ev <= 1.0)
        # The earlier touch along the path wins; on a tie the crash does.
        code = jnp.where(s_crash <= s_goal, CRASH, GOAL).astype(jnp.int32)
        hit_code = jnp.where(new_hit, code, hit_code)
        hit_x = jnp.where(new_hit, x0 + s_ev * dx, hit_x)
        hit_y = jnp.where(new_hit, y0 + s_ev * dy, hit_y)
        hit_vx = jnp.where(new_hit, u0 + s_ev * (pt.vx - u0), hit_vx)
        hit_vy = jnp.where(new_hit, w0 + s_ev * (pt.vy - w0), hit_vy)
        hit_t = jnp.where(new_hit, time0 + t0 + s_ev * (t1 - t0), hit_t)
        found = found | new_hit
        x0, y0, u0, w0, t0 = pt.px, pt.py, pt.vx, pt.vy, t1
    return DiscTouch(found, hit_code, hit_x, hit_y, hit_vx, hit_vy, hit_t)

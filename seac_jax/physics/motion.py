"""Closed-form motion of one phase: a point mass under a constant force and Coulomb friction.

Everything here is for one body (scalars); ``seac_jax.physics.phases`` runs the phases of
a control step and ``seac_jax.physics.batched`` batches them. A control step is a short
sequence of *phases*, each solved exactly:

* ``LINE``: from rest, a straight ramp along the force (or no motion at all while the
  force is within static friction), saturating at the speed limit.
* ``ARC``: moving below the speed limit. With ``g`` the force direction, ``a = |F|/m``,
  ``k = mu*g``, ``theta`` the angle of the velocity to ``g`` and ``sigma = int dt / s``,
  the equations ``ds/dt = a cos(theta) - k`` and ``s dtheta/dt = -a sin(theta)`` solve to
  ``v_g = s0 (A e1 - B e2)``, ``v_perp = s0 sin(theta0) e3`` with ``e1 = exp(-(k-a) sigma)``,
  ``e2 = exp(-(k+a) sigma)``, ``e3 = exp(-k sigma)``, ``A, B = (1 +- cos(theta0)) / 2``;
  time and position are integrals of exponentials (``_arc``). Only ``sigma(t)`` needs a
  few Newton steps; stops and the onset of the speed limit are found the same way.
* ``SAT``: at the speed limit with the force holding it there: the speed stays at the
  limit and ``u = tan(theta/2)`` decays as ``exp(-a t / v_max)`` (``_sat``).

A phase's end (time up, a stop, the onset of the speed limit) is a root of these closed
forms, found here; wall contacts are found in ``seac_jax.physics.walls``. Derivation and
checks: ``docs/physics.md``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.physics.brackets import bracketed_step
from seac_jax.trace_cache import trace_cache

LINE, ARC, SAT = 0, 1, 2

# Below this speed (m/s) the body is at rest; below this force (N) there is none.
REST_SPEED = 1e-6
NO_FORCE = 1e-6
# A force within this sine of the velocity's line acts along that line (1-D): the
# dropped sideways part is under 1e-3 |F| (7 mm/s^2 at most), a drift under 3.5 mm
# even over a whole 1 s step, and far less over the usual short ones.
ONE_D_SINE = 1e-3
# Stand-in for sigma = infinity (the body has come to rest).
SIGMA_REST = 1e7
# Iterations of the fixed-count root solvers (checked in tests/test_physics_motion.py).
END_ITERS = 4
SAT_ITERS = 5


class Phase(NamedTuple):
    """Constants of one phase: the motion is p0 + g*xg(q) + e*xe(q), v = g*vg(q) + e*ve(q)."""

    kind: jax.Array
    px: jax.Array
    py: jax.Array
    gx: jax.Array
    gy: jax.Array
    ex: jax.Array
    ey: jax.Array
    s0: jax.Array
    """Speed at the start, m/s."""
    alpha: jax.Array
    """(1 + cos theta0) / 2 (ARC)."""
    beta: jax.Array
    """(1 - cos theta0) / 2 (ARC)."""
    sin0: jax.Array
    """sin theta0 >= 0 (ARC)."""
    u0: jax.Array
    """tan(theta0 / 2) (SAT)."""
    a: jax.Array
    """|F| / m, m/s^2."""
    k: jax.Array
    """Friction deceleration mu*g, m/s^2."""
    a_line: jax.Array
    """Net acceleration of a LINE phase (0: held by static friction)."""
    vmax: jax.Array


class PointOnPhase(NamedTuple):
    """Where the body is at parameter q of a phase, and when."""

    px: jax.Array
    py: jax.Array
    vx: jax.Array
    vy: jax.Array
    t: jax.Array
    """Time since the phase began, s."""
    dt_dq: jax.Array
    """dt/dq: the speed in ARC (q = sigma), 1 in LINE and SAT (q = time)."""


def _one_minus_exp_over(x, e):
    """(1 - e) / x for e = exp(-x), accurate near x = 0 (Taylor series there)."""
    small = jnp.abs(x) < 0.05
    safe = jnp.where(small, 1.0, x)
    series = 1.0 - x * (0.5 - x * (1.0 / 6.0 - x / 24.0))
    return jnp.where(small, series, (1.0 - e) / safe)


def _exp(x):
    """exp, capped at exp(40) so that squares and products stay finite."""
    return jnp.exp(jnp.minimum(x, 40.0))


def atan_unit(z):
    """arctan for z in [0, 1], in elementwise arithmetic (XLA's CPU atan is ~15x slower)."""
    # Cephes atanf: reduce to |x| <= tan(pi/8), then an odd polynomial (error ~1e-7).
    big = z > 0.41421356
    x = jnp.where(big, (z - 1.0) / (z + 1.0), z)
    zz = x * x
    poly = (((8.05374449538e-2 * zz - 1.38776856032e-1) * zz + 1.99777106478e-1) * zz - 3.33329491539e-1) * zz * x + x
    return jnp.where(big, jnp.pi / 4, 0.0) + poly


def make_phase(px, py, vx, vy, fx, fy, friction_accel, mass, vmax) -> Phase:
    """The phase the body is in at (p, v) under force (fx, fy) N."""
    k = friction_accel
    speed = jnp.sqrt(vx * vx + vy * vy)
    force = jnp.sqrt(fx * fx + fy * fy)
    moving = speed > REST_SPEED
    has_force = force > NO_FORCE
    inv_s = 1.0 / jnp.maximum(speed, REST_SPEED)
    inv_f = 1.0 / jnp.maximum(force, NO_FORCE)
    # Frame: g along the force (along the motion when there is none), e across it on
    # the side of the velocity.
    gx = jnp.where(has_force, fx * inv_f, jnp.where(moving, vx * inv_s, 1.0))
    gy = jnp.where(has_force, fy * inv_f, jnp.where(moving, vy * inv_s, 0.0))
    cos0 = jnp.clip((vx * gx + vy * gy) * inv_s, -1.0, 1.0)
    cross = (gx * vy - gy * vx) * inv_s
    one_d = moving & (jnp.abs(cross) < ONE_D_SINE)
    # Nearly (anti)parallel: the motion is 1-D along the velocity's line, so the force
    # line is turned onto it (by < 1e-3 rad). Turning the velocity onto the force line
    # instead once pointed a body sliding along a wall into it: a contact at once, a
    # zero-length phase, again and again, and the body froze for the whole step.
    sign0 = jnp.where(cos0 >= 0.0, 1.0, -1.0)
    gx = jnp.where(one_d, sign0 * vx * inv_s, gx)
    gy = jnp.where(one_d, sign0 * vy * inv_s, gy)
    cross = jnp.where(one_d, 0.0, cross)
    side = jnp.where(cross >= 0.0, 1.0, -1.0)
    ex, ey = -side * gy, side * gx
    sin0 = jnp.where(one_d, 0.0, jnp.abs(cross))
    cos0 = jnp.where(one_d, sign0, cos0)
    a = force / mass
    # (1 +- cos) / 2 loses its digits near cos = -+1; there alpha * beta = sin^2 / 4 gives
    # the small one accurately (float32 round-off there once cost 5% of the speed limit).
    half_plus = 0.5 * (1.0 + cos0)
    half_minus = 0.5 * (1.0 - cos0)
    quarter_sin2 = 0.25 * sin0 * sin0
    alpha = jnp.where(cos0 >= 0.0, half_plus, quarter_sin2 / jnp.maximum(half_minus, 0.5))
    beta = jnp.where(cos0 >= 0.0, quarter_sin2 / jnp.maximum(half_plus, 0.5), half_minus)
    saturated = moving & (speed >= vmax * (1.0 - 1e-5)) & (a * cos0 >= k) & (cos0 > 0.0)
    kind = jnp.where(moving, jnp.where(saturated, SAT, ARC), LINE).astype(jnp.int32)
    u0 = sin0 / jnp.maximum(1.0 + cos0, 1e-12)
    a_line = jnp.maximum(a - k, 0.0)
    return Phase(kind, px, py, gx, gy, ex, ey, speed, alpha, beta, sin0, u0, a, k, a_line, vmax)


def _arc(ph: Phase, sigma):
    """ARC at sigma: (xg, xe, vg, ve, t, s)."""
    a, k, s0, al, be = ph.a, ph.k, ph.s0, ph.alpha, ph.beta
    t, s, e1, e2 = arc_time_speed(ph, sigma)
    e3 = jnp.sqrt(e1 * e2)
    vg = s0 * (al * e1 - be * e2)
    ve = s0 * ph.sin0 * e3
    xg = s0 * s0 * sigma * (
        al * al * _one_minus_exp_over(2.0 * (k - a) * sigma, e1 * e1)
        - be * be * _one_minus_exp_over(2.0 * (k + a) * sigma, e2 * e2)
    )
    xe = s0 * s0 * ph.sin0 * sigma * (
        al * _one_minus_exp_over((2.0 * k - a) * sigma, e1 * e3) + be * _one_minus_exp_over((2.0 * k + a) * sigma, e2 * e3)
    )
    return xg, xe, vg, ve, t, s


@trace_cache
def arc_time_speed(ph: Phase, sigma):
    """ARC time and speed at sigma, and the two decays e1, e2 (the part the root solvers need)."""
    a, k, s0, al, be = ph.a, ph.k, ph.s0, ph.alpha, ph.beta
    e1 = _exp(-(k - a) * sigma)
    e2 = _exp(-(k + a) * sigma)
    t = s0 * sigma * (al * _one_minus_exp_over((k - a) * sigma, e1) + be * _one_minus_exp_over((k + a) * sigma, e2))
    return t, s0 * (al * e1 + be * e2), e1, e2


def _sat(ph: Phase, tau):
    """SAT at time tau: (xg, xe, vg, ve)."""
    vmax, a = ph.vmax, jnp.maximum(ph.a, 1e-12)
    u0 = ph.u0
    u1 = u0 * jnp.exp(-a / vmax * tau)
    q0, q1 = 1.0 + u0 * u0, 1.0 + u1 * u1
    r = vmax * vmax / a
    xg = vmax * tau + r * jnp.log(q1 / q0)
    xe = 2.0 * r * atan_unit((u0 - u1) / (1.0 + u0 * u1))
    return xg, xe, vmax * (1.0 - u1 * u1) / q1, vmax * 2.0 * u1 / q1


def _line(ph: Phase, tau):
    """LINE at time tau: (xg, vg)."""
    acc = ph.a_line
    t_sat = ph.vmax / jnp.maximum(acc, 1e-12)
    tr = jnp.minimum(tau, t_sat)
    return 0.5 * acc * tr * tr + ph.vmax * (tau - tr), acc * tr


@trace_cache
def point_on(ph: Phase, q) -> PointOnPhase:
    """The body's state at parameter q of phase ph."""
    axg, axe, avg, ave, at, a_s = _arc(ph, jnp.where(ph.kind == ARC, q, 0.0))
    sxg, sxe, svg, sve = _sat(ph, jnp.where(ph.kind == SAT, q, 0.0))
    lxg, lvg = _line(ph, jnp.where(ph.kind == LINE, q, 0.0))
    is_arc, is_sat = ph.kind == ARC, ph.kind == SAT
    xg = jnp.where(is_arc, axg, jnp.where(is_sat, sxg, lxg))
    xe = jnp.where(is_arc, axe, jnp.where(is_sat, sxe, 0.0))
    vg = jnp.where(is_arc, avg, jnp.where(is_sat, svg, lvg))
    ve = jnp.where(is_arc, ave, jnp.where(is_sat, sve, 0.0))
    t = jnp.where(is_arc, at, q)
    dt_dq = jnp.where(is_arc, a_s, 1.0)
    return PointOnPhase(
        ph.px + ph.gx * xg + ph.ex * xe,
        ph.py + ph.gy * xg + ph.ey * xe,
        ph.gx * vg + ph.ex * ve,
        ph.gy * vg + ph.ey * ve,
        t,
        dt_dq,
    )


def _warp_rate(ph: Phase):
    """Rate lambda of the time-like parameter w = expm1(lambda sigma) / lambda (ARC), else 0.

    In sigma = int dt / s a stopping body runs off to infinity and a fast one crawls;
    w tracks the dominant exponential of t(sigma) instead (t is exactly linear in w for
    straight braking, nearly so elsewhere), so root finding in w behaves as in time.
    """
    lam = jnp.where(ph.alpha > 0.0, ph.a - ph.k, -(ph.k + ph.a))
    return jnp.where(ph.kind == ARC, lam, 0.0)


def to_warped(ph: Phase, q):
    """Phase parameter q -> time-like parameter w."""
    lam = _warp_rate(ph)
    x = lam * q
    small = jnp.abs(x) < 1e-4
    return jnp.where(small, q * (1.0 + 0.5 * x), jnp.expm1(x) / jnp.where(small, 1.0, lam))


def from_warped(ph: Phase, w):
    """Time-like parameter w -> phase parameter q (capped at SIGMA_REST)."""
    lam = _warp_rate(ph)
    x = lam * w
    small = jnp.abs(x) < 1e-4
    q = jnp.where(small, w * (1.0 - 0.5 * x), jnp.log1p(jnp.maximum(x, -1.0)) / jnp.where(small, 1.0, lam))
    return jnp.minimum(jnp.where(jnp.isfinite(q), q, SIGMA_REST), SIGMA_REST)


class PhaseEnd(NamedTuple):
    """Where a phase ends within the time left: its parameter and duration."""

    q: jax.Array
    time: jax.Array
    """Time the phase lasts (<= the time left)."""


def _time_to_stop(ph: Phase, e1=1.0, e2=1.0):
    """ARC time until the body stops, from the point with decays e1, e2 (default: the start).

    Meaningful only where it stops (``_arc_sigma``'s ``stops``): s integrated to sigma =
    infinity, each exponential term over its own rate.
    """
    a, k, al = ph.a, ph.k, ph.alpha
    dk_minus = jnp.where(a < k, k - a, 1.0)
    return ph.s0 * (jnp.where((al > 0.0) & (a < k), al * e1 / dk_minus, 0.0) + ph.beta * e2 / (k + a))


@trace_cache
def _arc_sigma(ph: Phase, time_left):
    """ARC parameter sigma at which ``time_left`` has passed (SIGMA_REST once at rest), whether it stopped, and when it stops."""
    a, k, s0, al, be = ph.a, ph.k, ph.s0, ph.alpha, ph.beta
    # ARC. A body that stops: friction beats the force (a < k), or it moves straight
    # against the force (alpha = 0) and stops before turning round.
    stops = (al <= 0.0) | (a < k)
    t_stop = jnp.where(stops, _time_to_stop(ph), jnp.inf)
    stopped = stops & (time_left >= t_stop)
    # Near a stop (t_stop < 2 * time_left), solve log(time to stop) = log(t_stop - T):
    # a log-sum of decaying exponentials, convex, so Newton from sigma = 0 rises
    # monotonically to the root. Elsewhere solve t(sigma) = T directly: concave when
    # a <= k (monotone from 0 as well), and with a bracket [0, hi] when a > k.
    near_stop = stops & ~stopped & (t_stop < 2.0 * time_left)
    log_target = jnp.log(jnp.maximum(t_stop - time_left, 1e-30))
    grows = (a > k) & (al > 0.0)
    # When a > k, t(sigma) lies between the growing term alone and the growing term
    # plus the whole decaying one: both invert in closed form and bracket the root.
    dk_plus = jnp.where(grows, a - k, 1.0)
    decaying = s0 * be / (k + a)

    def grow_inverse(time):
        ratio = dk_plus * time / jnp.maximum(s0 * al, 1e-30)
        exact = jnp.log1p(ratio) / dk_plus
        return jnp.where(ratio < 1e-4, time / jnp.maximum(s0 * al, 1e-30) * (1.0 - 0.5 * ratio), exact)

    hi = jnp.where(grows, grow_inverse(time_left), SIGMA_REST)
    lo = jnp.where(grows, grow_inverse(jnp.maximum(time_left - decaying, 0.0)), 0.0)
    # Where the growing term dominates, start from the end of the bracket that misses
    # the target by less: t(lo) = T - D e2(lo) and t(hi) = T + D (1 - e2(hi)), D the
    # decaying term's whole contribution. Elsewhere start from 0 (t still concave).
    miss_lo = decaying * _exp(-(k + a) * lo)
    miss_hi = decaying * (1.0 - _exp(-(k + a) * hi))
    sigma = jnp.where(grows & (time_left > decaying), jnp.where(miss_lo < miss_hi, lo, hi), 0.0)
    def newton(_, carry):
        sigma, lo, hi = carry
        t, s, e1, e2 = arc_time_speed(ph, sigma)
        s = jnp.maximum(s, 1e-30)
        rest = _time_to_stop(ph, e1, e2)
        ds = s0 * ((a - k) * al * e1 - (k + a) * be * e2)
        f_stop = jnp.log(jnp.maximum(rest, 1e-30)) - log_target
        f_t = t - time_left
        # Halley's correction (the curvature term), kept within [1/2, 2] of Newton's step.
        h_stop = jnp.clip(-f_stop * (ds * rest + s * s) / (2.0 * s * s), -1.0, 0.5)
        h_t = jnp.clip(f_t * ds / (2.0 * s * s), -1.0, 0.5)
        step_stop = f_stop * rest / s / (1.0 - h_stop)
        step_t = -f_t / s / (1.0 - h_t)
        lo = jnp.where(t <= time_left, jnp.maximum(lo, sigma), lo)
        hi = jnp.where(t >= time_left, jnp.minimum(hi, sigma), hi)
        new = sigma + jnp.where(near_stop, step_stop, step_t)
        return jnp.where(grows, bracketed_step(sigma, new, lo, hi), jnp.maximum(new, 0.0)), lo, hi

    # A loop, not unrolled: the compiled program stays small (compile time).
    sigma, _, _ = jax.lax.fori_loop(0, END_ITERS, newton, (sigma, lo, hi))
    return jnp.where(stopped, SIGMA_REST, sigma), stopped, t_stop


def param_at_time(ph: Phase, time):
    """Phase parameter q at which ``time`` has passed since the phase began."""
    sigma, _, _ = _arc_sigma(ph, time)
    return jnp.where(ph.kind == ARC, sigma, time)


def phase_end(ph: Phase, time_left) -> PhaseEnd:
    """End of the phase: the time left runs out, the body stops, or it reaches the limit."""
    a, k, s0, al, be = ph.a, ph.k, ph.s0, ph.alpha, ph.beta
    is_arc = ph.kind == ARC
    # t_stop is inf where the body does not stop; it is read only where it stopped.
    sigma, stopped, t_stop = _arc_sigma(ph, time_left)
    t_end, s_end, _, _ = arc_time_speed(ph, sigma)
    # The speed limit: s(sigma) = vmax on the rising branch. log s is a log-sum of
    # exponentials (convex), so Newton from the right (sigma_end) falls monotonically
    # onto the root.
    hits_limit = (a > k) & ~stopped & (s_end > ph.vmax)
    log_vmax = jnp.log(ph.vmax)
    # The steps start from sigma_end. (Starting from the closer sigma where the growing
    # term alone reaches the limit, min(sigma_end, log(vmax / (s0 alpha)) / (a - k)),
    # gave the same accuracy on tests/test_physics_motion.py's phases: |s - vmax| <= 3e-6.)
    def limit_newton(_, sig_s):
        _, s, e1, e2 = arc_time_speed(ph, sig_s)
        s = jnp.maximum(s, 1e-30)
        slope = s0 * ((a - k) * al * e1 - (k + a) * be * e2) / s
        curve = s0 * ((a - k) ** 2 * al * e1 + (k + a) ** 2 * be * e2) / s - slope * slope
        f = jnp.log(s) - log_vmax
        slope = jnp.maximum(slope, 1e-12)
        # Halley's correction: the root can sit close to the minimum of log s.
        h = jnp.clip(f * curve / (2.0 * slope * slope), -1.0, 0.5)
        return sig_s - f / slope / (1.0 - h)

    sig_s = jax.lax.fori_loop(0, SAT_ITERS, limit_newton, sigma)
    sig_s = jnp.clip(sig_s, 0.0, sigma)
    t_s, _, _, _ = arc_time_speed(ph, sig_s)
    arc_q = jnp.where(hits_limit, sig_s, sigma)
    # A body that stops under a force within static friction stays put: the phase
    # takes all the time left. A stopped body whose force beats friction (it moved
    # straight against the force) ends the phase at rest and starts a LINE.
    arc_time = jnp.where(hits_limit, t_s, jnp.where(stopped, jnp.where(a <= k, time_left, t_stop), jnp.minimum(t_end, time_left)))
    q = jnp.where(is_arc, arc_q, time_left)
    return PhaseEnd(q, jnp.where(is_arc, arc_time, time_left))

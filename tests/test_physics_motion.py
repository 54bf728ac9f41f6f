"""seac_jax.physics.motion: the closed forms against the equations they solve, and the root solvers."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.env import EnvParams
from seac_jax.physics import motion

from .rounding import COMPILATIONS, run_compiled

P = EnvParams()
K = P.friction_coefficient * P.gravity


def random_phases(seed, n, speed_power=1.0):
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * np.pi, n)
    speed = P.max_speed * rng.uniform(0, 1, n) ** speed_power
    vel = np.stack([np.cos(ang), np.sin(ang)], 1) * speed[:, None]
    force = rng.uniform(-P.force_limit, P.force_limit, (n, 2))
    return vel.astype(np.float32), force.astype(np.float32)


def phase_of(v, f):
    return motion.make_phase(jnp.float32(0.0), jnp.float32(0.0), v[0], v[1], f[0], f[1], jnp.float32(K), jnp.float32(P.mass), jnp.float32(P.max_speed))


def test_arc_closed_form_solves_the_equations_of_motion():
    # Integrate dv/dsigma = a s g - k v, dt/dsigma = s, dp/dsigma = s v (the equations in
    # sigma = int dt/s) with float64 RK4 and compare with the closed form at sigma.
    vel, force = random_phases(0, 64)
    sigma = np.float32(0.4)
    pts = jax.jit(jax.vmap(lambda v, f: motion._arc(phase_of(v, f), sigma)))(vel, force)
    phs = jax.vmap(phase_of)(vel, force)
    checked = 0
    for i in range(len(vel)):
        if int(phs.kind[i]) != motion.ARC:
            continue
        f = force[i].astype(np.float64)
        a = np.linalg.norm(f) / P.mass
        g = f / np.linalg.norm(f)
        e = np.array([float(phs.ex[i]), float(phs.ey[i])])

        def rhs(y):
            v = y[:2]
            s = np.linalg.norm(v)
            return np.concatenate([a * s * g - K * v, [s], s * v])

        y = np.concatenate([vel[i].astype(np.float64), [0.0, 0.0, 0.0]])
        steps = 2000
        h = float(sigma) / steps
        for _ in range(steps):
            k1 = rhs(y)
            k2 = rhs(y + h / 2 * k1)
            k3 = rhs(y + h / 2 * k2)
            k4 = rhs(y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xg, xe, vg, ve, t, s = (float(x[i]) for x in pts)
        np.testing.assert_allclose([vg, ve], [y[:2] @ g, y[:2] @ e], atol=2e-5)
        np.testing.assert_allclose(t, y[2], rtol=2e-5, atol=1e-6)
        np.testing.assert_allclose([xg, xe], [y[3:] @ g, y[3:] @ e], atol=2e-5)
        np.testing.assert_allclose(s, np.linalg.norm(y[:2]), rtol=2e-5, atol=1e-6)
        checked += 1
    assert checked > 40


@pytest.mark.parametrize("compilation", COMPILATIONS)
@pytest.mark.parametrize("speed_power", [1.0, 4.0])
def test_phase_end_meets_its_conditions(speed_power, compilation):
    # The phase ends when the time is up (t = T), at a stop (speed 0) or at the onset of
    # the speed limit (speed = v_max, earlier than T); never later than T. However the
    # program rounds (tests/rounding.py).
    vel, force = random_phases(1, 20000, speed_power)
    time_left = np.random.default_rng(2).uniform(0.01, 1.0, len(vel)).astype(np.float32)

    def run(v, f, T):
        ph = phase_of(v, f)
        end = motion.phase_end(ph, T)
        pt = motion.point_on(ph, end.q)
        return ph.kind, end.time, pt.t, jnp.sqrt(pt.vx**2 + pt.vy**2), end.q

    outputs = run_compiled(jax.vmap(run), vel, force, time_left, compilation=compilation)
    kind, time, t, speed, q = (np.asarray(x) for x in outputs)
    assert np.all(time <= time_left * (1 + 1e-6))
    assert np.all(speed <= P.max_speed * (1 + 1e-5))
    arc = kind == motion.ARC
    moving = speed > 1e-3
    early = time < time_left - 5e-5
    # Time up: the phase's own clock agrees with the time asked for.
    full = arc & moving & ~early
    np.testing.assert_allclose(t[full], time_left[full], atol=5e-5)
    # Ended early while moving: the speed limit was reached, then and not later.
    limited = arc & moving & early
    assert limited.sum() > 100
    np.testing.assert_allclose(speed[limited], P.max_speed, atol=1e-4)
    np.testing.assert_allclose(t[limited], time[limited], atol=5e-5)
    # A stop: at rest there.
    stopped = arc & (q >= motion.SIGMA_REST)
    assert stopped.sum() > 100
    assert np.all(speed[stopped] <= 1e-6)


def test_atan_unit_matches_numpy():
    z = np.linspace(0.0, 1.0, 10001, dtype=np.float32)
    np.testing.assert_allclose(np.asarray(jax.jit(motion.atan_unit)(z)), np.arctan(z.astype(np.float64)), atol=3e-7)


def test_warped_parameter_round_trips():
    vel, force = random_phases(7, 2000)
    q = np.random.default_rng(8).uniform(0.0, 3.0, len(vel)).astype(np.float32)

    def run(v, f, q):
        ph = phase_of(v, f)
        return motion.from_warped(ph, motion.to_warped(ph, q))

    back = np.asarray(jax.jit(jax.vmap(run))(vel, force, q))
    np.testing.assert_allclose(back, q, rtol=2e-5, atol=1e-6)

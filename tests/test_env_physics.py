"""simulate_action against closed forms, a fine float64 integration, and invariants."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seac_jax.env import EnvParams, simulate_action

from .reference_physics import integrate

P = EnvParams()
FRICTION = P.friction_coefficient * P.mass * P.gravity  # 35.30 N
SIM = jax.jit(simulate_action)
DURATIONS = np.linspace(P.min_duration, P.max_duration, 34)
# Straight lines along x, along y, and along a diagonal: 1-D motion in any direction.
DIRECTIONS = [np.array([1.0, 0.0]), np.array([0.0, -1.0]), np.array([0.6, 0.8])]


def ramp(v0, a, t, vmax=P.max_speed):
    """Closed form: accelerate at a >= 0 from v0, saturating at vmax. (dist, speed)."""
    t_sat = (vmax - v0) / a if a > 0 else np.inf
    tt = min(t, t_sat)
    return v0 * tt + 0.5 * a * tt**2 + vmax * (t - tt), min(v0 + a * tt, vmax)


def brake(v0, d, t):
    """Closed form: decelerate at d > 0 from v0 >= 0 until rest. (dist, speed, t_stop)."""
    ts = min(v0 / d, t)
    return v0 * ts - 0.5 * d * ts**2, v0 - d * ts, v0 / d


def check_line(direction, start, speed0, force_along, duration, dist, speed):
    pos, vel = SIM(P, start, speed0 * direction, force_along * direction, duration)
    np.testing.assert_allclose(np.asarray(pos), start + dist * direction, atol=1e-3)
    np.testing.assert_allclose(np.asarray(vel), speed * direction, atol=1e-3)


@pytest.mark.parametrize("direction", DIRECTIONS)
@pytest.mark.parametrize("duration", DURATIONS)
def test_from_rest_accelerates_then_saturates(direction, duration):
    start = -0.95 * direction
    for force in (40.0, 70.0, 100.0):
        dist, speed = ramp(0.0, (force - FRICTION) / P.mass, duration)
        check_line(direction, start, 0.0, force, duration, dist, speed)


@pytest.mark.parametrize("direction", DIRECTIONS)
@pytest.mark.parametrize("duration", DURATIONS)
def test_coasting_stops_by_friction(direction, duration):
    start = -0.9 * direction
    for speed0 in (0.3, 1.0, 2.0):
        dist, speed, _ = brake(speed0, FRICTION / P.mass, duration)
        check_line(direction, start, speed0, 0.0, duration, dist, speed)


@pytest.mark.parametrize("direction", DIRECTIONS)
@pytest.mark.parametrize("duration", DURATIONS)
def test_force_within_static_friction_holds_at_rest(direction, duration):
    for force in (0.0, 10.0, FRICTION * 0.999):
        check_line(direction, np.zeros(2), 0.0, force, duration, 0.0, 0.0)
        check_line(direction, np.zeros(2), 0.0, -force, duration, 0.0, 0.0)


@pytest.mark.parametrize("direction", DIRECTIONS)
@pytest.mark.parametrize("duration", DURATIONS)
def test_braking_to_rest_then_reversing(direction, duration):
    start = 0.2 * direction  # room to travel either way without touching a wall
    for speed0, force in ((1.0, -100.0), (2.0, -60.0), (0.5, -30.0)):
        # Force against the motion: decelerate at (|F| + f)/m, stop, then reverse only
        # if |F| > f, at (|F| - f)/m.
        d1, v1, t_stop = brake(speed0, (-force + FRICTION) / P.mass, duration)
        if duration > t_stop and -force > FRICTION:
            d2, v2 = ramp(0.0, (-force - FRICTION) / P.mass, duration - t_stop)
            dist, speed = d1 - d2, -v2
        else:
            dist, speed = d1, v1
        check_line(direction, start, speed0, force, duration, dist, speed)


@pytest.mark.parametrize("duration", DURATIONS[::3])
def test_wall_stops_motion_and_holds_against_push(duration):
    # Pushed toward the +x wall from rest: it reaches the wall, stops there, and stays.
    start = np.array([0.7, 0.0])
    dist, speed = ramp(0.0, (100.0 - FRICTION) / P.mass, duration)
    pos, vel = SIM(P, start, np.zeros(2), np.array([100.0, 0.0]), duration)
    if start[0] + dist < 1.0:
        np.testing.assert_allclose(np.asarray(pos), [start[0] + dist, 0.0], atol=1e-3)
        np.testing.assert_allclose(np.asarray(vel), [speed, 0.0], atol=1e-3)
    else:
        np.testing.assert_allclose(np.asarray(pos), [1.0, 0.0], atol=1e-6)
        np.testing.assert_allclose(np.asarray(vel), [0.0, 0.0], atol=1e-6)


def test_sliding_along_wall_feels_only_tangential_force():
    # At rest on the +x wall, pushed into it and along it: the wall takes the normal
    # component, so the motion is the 1-D ramp of the tangential force alone.
    pos, vel = SIM(P, np.array([1.0, -0.5]), np.zeros(2), np.array([100.0, 60.0]), 0.5)
    dist, speed = ramp(0.0, (60.0 - FRICTION) / P.mass, 0.5)
    np.testing.assert_allclose(np.asarray(pos), [1.0, -0.5 + dist], atol=1e-3)
    np.testing.assert_allclose(np.asarray(vel), [0.0, speed], atol=1e-3)
    # A tangential force below friction does not move it, however hard it is pushed.
    pos, vel = SIM(P, np.array([1.0, -0.5]), np.zeros(2), np.array([100.0, 30.0]), 0.5)
    np.testing.assert_allclose(np.asarray(pos), [1.0, -0.5], atol=1e-6)
    np.testing.assert_allclose(np.asarray(vel), [0.0, 0.0], atol=1e-6)


@pytest.mark.parametrize(
    "start, velocity, force",
    [
        ((0.48, 1.0), (0.5135, 0.0), (-30.0, -0.02)),
        ((-1.0, 0.3), (0.0, -0.6), (0.015, 25.0)),
        ((0.2, -1.0), (-0.7, 0.0), (20.0, 0.01)),
        ((1.0, 0.0), (0.0, 0.4), (-0.01, -10.0)),
    ],
)
def test_sliding_along_wall_brakes_under_a_nearly_opposite_force(start, velocity, force):
    # Sliding along a wall, braked by a force within 1e-3 rad of straight against the
    # motion and pulling a hair away from the wall, below static friction: a 1-D brake to
    # rest, then it stays. (This body once froze for the whole step: the 1-D motion was
    # put on the force's line, which pointed into the wall, and each phase ended at once.)
    start, velocity, force = (np.array(x) for x in (start, velocity, force))
    speed = np.linalg.norm(velocity)
    dist, end_speed, _ = brake(speed, np.linalg.norm(force) / P.mass + FRICTION / P.mass, 0.3)
    pos, vel = SIM(P, start, velocity, force, 0.3)
    np.testing.assert_allclose(np.asarray(pos), start + dist * velocity / speed, atol=1e-4)
    np.testing.assert_allclose(np.asarray(vel), np.zeros(2), atol=1e-4)
    assert end_speed == 0.0


def random_cases(seed, n):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-1, 1, (n, 2))
    angle = rng.uniform(0, 2 * np.pi, n)
    speed = rng.uniform(0, P.max_speed, n)
    vel = np.stack([np.cos(angle), np.sin(angle)], 1) * speed[:, None]
    force = rng.uniform(-P.force_limit, P.force_limit, (n, 2))
    duration = rng.uniform(P.min_duration, P.max_duration, n)
    return pos, vel, force, duration


# One jitted batch for every call (its static fields, such as substeps, key its programs).
SIM_BATCH = jax.jit(jax.vmap(simulate_action, in_axes=(None, 0, 0, 0, 0)))


def errors_against_reference(params, cases, reference):
    pos, vel = SIM_BATCH(params, *cases)
    pos, vel = np.asarray(pos, np.float64), np.asarray(vel, np.float64)
    ref_pos, ref_vel = reference
    pos_err = np.linalg.norm(pos - ref_pos, axis=1)
    # The velocity normal to a wall jumps to 0 at contact: where one solution has just
    # touched a wall and the other not, only the velocity along the wall is compared.
    half = params.world_half_size
    mismatch = (np.abs(ref_pos) >= half - 1e-9) != (np.abs(pos) >= half - 1e-6)
    vel_err = np.linalg.norm(np.where(mismatch, 0.0, vel - ref_vel), axis=1)
    return pos_err, vel_err


@pytest.fixture(scope="module")
def random_2d():
    cases = random_cases(seed=0, n=600)
    return cases, integrate(P, *cases, dt=2e-5)


def test_2d_matches_fine_float64_integration(random_2d):
    cases, reference = random_2d
    pos_err, vel_err = errors_against_reference(P, cases, reference)
    # The bounds (median 1 mm, worst 2 cm and 0.05 m/s) ...
    assert np.median(pos_err) <= 1e-3, np.median(pos_err)
    assert pos_err.max() <= 2e-2, pos_err.max()
    assert vel_err.max() <= 5e-2, vel_err.max()
    # ... and what the exact phases reach (measured: median 0.0025 mm, worst 0.043 mm,
    # 0.0004 m/s), with margin: a regression to an approximate integrator fails here.
    assert np.median(pos_err) <= 2e-5, np.median(pos_err)
    assert pos_err.max() <= 2e-3, pos_err.max()
    assert vel_err.max() <= 1e-2, vel_err.max()


def test_2d_converges_to_the_exact_solution(random_2d):
    # There is no internal step: the phases are exact, so once there are enough of them
    # for every event of a step, more change nothing, and what is left is the
    # reference's own (first-order) error: it shrinks with the reference's step.
    cases, reference = random_2d
    few, _ = errors_against_reference(P.replace(substeps=2), cases, reference)
    default, _ = errors_against_reference(P, cases, reference)
    more, _ = errors_against_reference(P.replace(substeps=8), cases, reference)
    assert np.quantile(few, 0.99) > 10 * np.quantile(default, 0.99)
    np.testing.assert_allclose(more, default, atol=1e-6)
    # The first 80 cases against a reference of a 5x finer step (the same batch of 600 is
    # simulated, so its program is the one compiled above).
    finer = integrate(P, *(c[:80] for c in cases), dt=4e-6)
    refined = tuple(np.concatenate([f, r[80:]]) for f, r in zip(finer, reference, strict=True))
    err_coarse = default[:80]
    err_fine = errors_against_reference(P, cases, refined)[0][:80]
    assert np.mean(err_fine) < 0.5 * np.mean(err_coarse), (np.mean(err_fine), np.mean(err_coarse))


finite = st.floats(-1e3, 1e3, allow_nan=False)
coord = st.floats(-1.0, 1.0)
speed_component = st.floats(-1.4, 1.4)  # |v| <= 2 m/s
force_component = st.floats(-100.0, 100.0)
duration_st = st.floats(0.01, 1.0)


@settings(max_examples=150, deadline=None)
@given(coord, coord, speed_component, speed_component, force_component, force_component, duration_st)
def test_speed_and_world_bounds(px, py, vx, vy, fx, fy, duration):
    pos, vel = SIM(P, np.array([px, py]), np.array([vx, vy]), np.array([fx, fy]), duration)
    pos, vel = np.asarray(pos), np.asarray(vel)
    assert np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
    assert np.linalg.norm(vel) <= P.max_speed * (1 + 1e-5)
    assert np.all(np.abs(pos) <= P.world_half_size)


@settings(max_examples=150, deadline=None)
@given(coord, coord, speed_component, speed_component, duration_st)
def test_friction_never_adds_energy_without_force(px, py, vx, vy, duration):
    pos, vel = SIM(P, np.array([px, py]), np.array([vx, vy]), np.zeros(2), duration)
    speed0 = np.hypot(vx, vy)
    speed1 = float(np.linalg.norm(np.asarray(vel)))
    assert speed1 <= speed0 + 1e-6
    # Coasting covers at most the braking distance v^2 / (2 f/m).
    travelled = float(np.linalg.norm(np.asarray(pos) - np.array([px, py])))
    assert travelled <= speed0**2 / (2 * FRICTION / P.mass) + 1e-5


@settings(max_examples=150, deadline=None)
@given(coord, coord, st.floats(0, 2 * np.pi), st.floats(0.0, 0.999), duration_st)
def test_static_friction_holds_body_at_rest(px, py, angle, fraction, duration):
    force = FRICTION * fraction * np.array([np.cos(angle), np.sin(angle)])
    pos, vel = SIM(P, np.array([px, py]), np.zeros(2), force, duration)
    np.testing.assert_array_equal(np.asarray(vel), np.zeros(2, np.float32))
    np.testing.assert_allclose(np.asarray(pos), [px, py], atol=1e-7)


def test_simulate_action_jit_matches_eager():
    # Eager mode runs every Newton step of every phase op by op: a few cases suffice.
    cases = random_cases(seed=5, n=8)
    for i in range(8):
        args = tuple(c[i] for c in cases)
        with jax.disable_jit():
            eager = simulate_action(P, *args)
        jitted = SIM(P, *args)
        for e, j in zip(eager, jitted):
            np.testing.assert_allclose(np.asarray(e), np.asarray(j), rtol=1e-5, atol=1e-6)


def test_params_are_traced_so_friction_can_be_swept():
    mus = jnp.array([0.1, 0.18, 0.6])
    params = jax.vmap(lambda mu: P.replace(friction_coefficient=mu))(mus)
    sweep = jax.vmap(simulate_action, in_axes=(0, None, None, None, None))
    pos, _ = sweep(params, jnp.zeros(2), jnp.zeros(2), jnp.array([100.0, 0.0]), 0.5)
    for mu, x in zip(np.asarray(mus), np.asarray(pos[:, 0])):
        f = mu * P.mass * P.gravity
        expected = ramp(0.0, max(100.0 - f, 0.0) / P.mass, 0.5)[0]
        assert abs(x - expected) < 1e-3

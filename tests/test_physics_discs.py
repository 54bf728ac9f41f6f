"""The swept crash on curved paths, against a float64 reference that samples the path every 1e-5 s.

Random steps of a moving body (it keeps moving, far from any wall; it may reach the speed limit)
with the obstacle placed around the true path, touching it by a few millimetres or
missing it by as much. The env must report every touch deeper than 0.1 mm, no crash
with a clearance above 0.1 mm, the contact within 1 ms and the body stopped on the
circle at the contact point.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.env import EnvParams, simulate_step, simulate_step_batch
from tests import reference_physics

# Walls far away: the phases here are an ARC and perhaps a SAT, which the reference integrates.
P = EnvParams(world_half_size=50.0)
R = float(P.obstacle_radius)
FAR_GOAL = (40.0, 40.0)
DEPTH = 1e-4  # touches deeper (and clearances wider) than this must be called right, m
CHUNK = 100


def _random_phases(rng, n):
    """Moving bodies under a random force for a random duration (the env's ranges)."""
    angle = rng.uniform(0, 2 * np.pi, n)
    speed = rng.uniform(0.2, 1.8, n)
    vel = np.stack([np.cos(angle), np.sin(angle)], 1) * speed[:, None]
    force = rng.uniform(-1, 1, (n, 2)) * float(P.force_limit)
    duration = rng.uniform(0.05, 1.0, n)
    return np.zeros((n, 2)), vel, force, duration


def _point_at(nodes, when):
    """Position and heading of the reference path (``moving_nodes``) at (about) time ``when`` (B,)."""
    t, p, v = nodes
    rows = np.arange(len(when))
    i = np.argmin(np.abs(t - when), axis=0)
    heading = v[i, rows]
    return p[i, rows], heading / np.maximum(np.linalg.norm(heading, axis=1, keepdims=True), 1e-12)


def _obstacles_around_paths(rng, nodes, duration):
    """An obstacle beside each path: at r + u from a random point of it, u in +-3 mm."""
    n = len(duration)
    at, heading = _point_at(nodes, rng.uniform(0.0, 1.0, n) * duration)
    side = np.where(rng.uniform(size=n) < 0.5, 1.0, -1.0)
    normal = side[:, None] * np.stack([-heading[:, 1], heading[:, 0]], 1)
    # Mostly beside the path (grazes), sometimes across it (deep touches).
    tilt = rng.uniform(-1.0, 1.0, n) * np.where(rng.uniform(size=n) < 0.8, 0.3, 1.2)
    c, s = np.cos(tilt), np.sin(tilt)
    direction = np.stack([c * normal[:, 0] - s * normal[:, 1], s * normal[:, 0] + c * normal[:, 1]], 1)
    return at + direction * (R + rng.uniform(-3e-3, 3e-3, n))[:, None]


_step_vmap = jax.jit(jax.vmap(lambda p, v, f, d, g, o: simulate_step(P, p, v, f, d, g, o)))
_step_batch = jax.jit(lambda p, v, f, d, g, o: simulate_step_batch(P, p, v, f, d, g, o))


def _env(step, pos, vel, force, duration, obstacle, chunk):
    """The env's StepOutcome fields as float64 NumPy arrays, computed ``chunk`` rows at a time."""
    n = len(duration)
    pad = -n % chunk
    args = [np.concatenate([a, np.repeat(a[-1:], pad, 0)]).astype(np.float32) for a in (pos, vel, force, duration, obstacle)]
    goal = np.broadcast_to(np.float32(FAR_GOAL), (chunk, 2))
    outs = []
    for i in range(0, n + pad, chunk):
        p, v, f, d, o = (jnp.asarray(a[i:i + chunk]) for a in args)
        outs.append(jax.device_get(step(p, v, f, d, goal, o)))
    return {k: np.concatenate([np.asarray(getattr(o, k), np.float64) for o in outs])[:n] for k in outs[0]._fields}


def _check(seed, n, step, chunk, least_valid):
    """Draw n steps with obstacles beside them; compare the env with the reference on the
    (at least ``least_valid``) that keep moving."""
    rng = np.random.default_rng(seed)
    pos, vel, force, duration = _random_phases(rng, n)
    nodes = reference_physics.moving_nodes(P, pos, vel, force, duration)
    obstacle = _obstacles_around_paths(rng, nodes, duration)
    clearance, t_ref, p_ref, s_lo = reference_physics.disc_touches(P, pos, vel, force, duration, obstacle, R, nodes=nodes)
    valid = (s_lo > 0.05) & (np.linalg.norm(obstacle - pos, axis=1) > R + 1e-3)
    out = _env(step, pos, vel, force, duration, obstacle, chunk)
    crashed = out["crashed"] > 0.5
    missed = valid & (clearance < -DEPTH) & ~crashed
    false = valid & (clearance > DEPTH) & crashed
    both = valid & crashed & ~np.isnan(t_ref)
    assert valid.sum() >= least_valid and (valid & (clearance < -DEPTH)).sum() >= 0.2 * n and (valid & (clearance > DEPTH)).sum() >= 0.2 * n
    assert not missed.any(), f"{missed.sum()} touches missed, deepest {-clearance[missed].min() * 1e3:.3f} mm"
    assert not false.any(), f"{false.sum()} false crashes, clearance up to {clearance[false].max() * 1e3:.3f} mm"
    time_error = np.abs(out["elapsed"] - t_ref)[both]
    assert time_error.max() < 1e-3, f"contact time off by {time_error.max() * 1e3:.3f} ms"
    end = out["pos"]
    on_circle = np.abs(np.linalg.norm(end - obstacle, axis=1) - R)[both]
    assert on_circle.max() < 2e-5, f"stopped {on_circle.max() * 1e3:.4f} mm off the circle"
    at_contact = np.linalg.norm(end - p_ref, axis=1)[both]
    assert at_contact.max() < 1e-3, f"stopped {at_contact.max() * 1e3:.3f} mm from the contact point"
    # A step without a crash runs its whole duration.
    assert np.all(np.abs(out["elapsed"] - duration)[valid & ~crashed] < 1e-6)


def test_curved_crashes_match_the_float64_reference():
    _check(0, 400, _step_vmap, CHUNK, least_valid=300)


@pytest.mark.slow
@pytest.mark.arithmetic
def test_curved_crashes_match_the_float64_reference_over_ten_thousand_phases():
    # The batched path (gathered event solve), as the trainers run it; ~84% keep moving.
    _check(1, 12_500, _step_batch, 1250, least_valid=10_000)


def test_the_issue_example_one_second_step_under_a_sideways_force():
    # v = (1, 0) m/s, F = (0, 100) N for 1 s; the obstacle at 160 places along the path on
    # either side, its centre 4.5 cm or 4.0 cm from the path (touches; the radius is 5 cm)
    # or 6 cm (a miss). The 4 chords of old missed 18, 6 and none of them and reported 8
    # of the misses as crashes.
    n = 160
    when = (np.arange(n) + 0.5) / n
    start = (np.zeros((n, 2)), np.tile([1.0, 0.0], (n, 1)), np.tile([0.0, 100.0], (n, 1)), np.ones(n))
    at, heading = _point_at(reference_physics.moving_nodes(P, *start), when)
    normal = np.stack([-heading[:, 1], heading[:, 0]], 1)
    cases = [(d, side) for d in (0.045, 0.040, 0.060) for side in (1.0, -1.0)]
    obstacle = np.concatenate([at + side * normal * d for d, side in cases])
    m = len(obstacle)
    pos, vel, force, duration = np.zeros((m, 2)), np.tile([1.0, 0.0], (m, 1)), np.tile([0.0, 100.0], (m, 1)), np.ones(m)
    touch = np.repeat([d < R for d, _ in cases], n)
    clearance, *_ = reference_physics.disc_touches(P, pos, vel, force, duration, obstacle, R)
    keep = np.linalg.norm(obstacle - pos, axis=1) > R + 1e-3  # not at the start
    assert np.all((clearance < -DEPTH) == touch)
    out = _env(_step_vmap, pos, vel, force, duration, obstacle, CHUNK)
    wrong = ((out["crashed"] > 0.5) != touch) & keep
    assert not wrong.any(), [cases[i // n] for i in np.nonzero(wrong)[0]]

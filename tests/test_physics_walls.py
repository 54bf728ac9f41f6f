"""seac_jax.physics.walls: the first wall contact of a phase, found exactly."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.physics import motion, walls

from .rounding import COMPILATIONS, run_compiled
from .test_physics_motion import K, P, random_phases


@pytest.mark.parametrize("compilation", COMPILATIONS)
def test_wall_contact_is_the_first_crossing_and_lies_on_the_wall(compilation):
    rng = np.random.default_rng(5)
    n = 4000
    vel, force = random_phases(6, n)
    start = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    time_left = rng.uniform(0.01, 1.0, n).astype(np.float32)
    fractions = np.linspace(0.0, 1.0, 41, dtype=np.float32)[1:]

    def run(p, v, f, T):
        ph = motion.make_phase(p[0], p[1], v[0], v[1], f[0], f[1], jnp.float32(K), jnp.float32(P.mass), jnp.float32(P.max_speed))
        end = motion.phase_end(ph, T)
        end_pt = motion.point_on(ph, end.q)
        q, wall = walls.wall_contact(ph, end.q, jnp.float32(1.0), 0, end_pt)
        at = motion.point_on(ph, jnp.where(jnp.isfinite(q), q, 0.0))
        # x along the path before the contact (fractions of the contact's time).
        t_hit = jnp.where(jnp.isfinite(q), at.t, end_pt.t)
        before = jax.vmap(lambda fr: motion.point_on(ph, motion.param_at_time(ph, fr * t_hit * 0.999)).px)(fractions)
        return q, wall, at.px, before, end_pt.px

    outputs = run_compiled(jax.vmap(run), start, vel, force, time_left, compilation=compilation)
    q, wall, x_at, before, x_end = (np.asarray(a) for a in outputs)
    hit = np.isfinite(q)
    assert hit.sum() > 200
    np.testing.assert_allclose(x_at[hit], wall[hit], atol=2e-5)
    # No earlier crossing: the path stays inside up to the contact.
    assert np.all(np.abs(before[hit]) <= 1.0 + 1e-5)
    # Where none is reported, the whole phase stays inside (checked on 40 points).
    assert np.all(np.abs(before[~hit]) <= 1.0 + 1e-5)
    assert np.all(np.abs(x_end[~hit]) <= 1.0 + 1e-5)

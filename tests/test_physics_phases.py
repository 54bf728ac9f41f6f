"""seac_jax.physics.phases: the phase loop's bookkeeping (which bodies run the costly solve)."""

from __future__ import annotations

import jax.numpy as jnp

from seac_jax.env import EnvParams
from seac_jax.physics.discs import CRASH
from seac_jax.physics.phases import Piece, phase_core

P = EnvParams()


def test_a_crashed_body_is_not_sent_through_the_event_solve_again():
    # After a crash the body rests touching the obstacle, so its "path" is near it; the
    # later phases must leave it alone (inactive), not flag it for the costly solve.
    crashed = Piece(*(jnp.float32(v) for v in (-0.05, 0.0, 2.0, 0.0)), jnp.int32(CRASH), jnp.float32(0.225))
    live = crashed._replace(event=jnp.int32(0))
    args = (jnp.array([100.0, 0.0], jnp.float32), jnp.float32(1.0), jnp.array([0.8, 0.8], jnp.float32), jnp.zeros(2, jnp.float32))
    assert bool(phase_core(P, live, *args, with_events=True).needs_events)
    core = phase_core(P, crashed, *args, with_events=True)
    assert not bool(core.active) and not bool(core.needs_events)

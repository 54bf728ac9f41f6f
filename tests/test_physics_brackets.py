"""seac_jax.physics.brackets: a Newton step kept inside the bracket that holds the root."""

from __future__ import annotations

import jax
import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from seac_jax.physics.brackets import ROUNDOFF, bracketed_step

STEP = jax.jit(bracketed_step)
f32 = np.float32


@settings(max_examples=400, deadline=None)
@given(
    st.floats(-1e3, 1e3, width=32, allow_subnormal=False),
    st.floats(0.0, 1e3, width=32, allow_subnormal=False),
    st.booleans(),
    st.floats(-3.0, 3.0),
    st.sampled_from([ROUNDOFF, 1.0, 1e4]),
    st.sampled_from([None, np.nan, np.inf, -np.inf]),
)
def test_the_next_iterate_stays_in_the_bracket(lo, width, from_hi, step, scale, special):
    # As in the solvers, the step starts from an end of the bracket (the iterate that set it).
    lo, hi = f32(lo), f32(f32(lo) + f32(width))
    q = hi if from_hi else lo
    size = max(abs(float(lo)), abs(float(hi)))
    new = f32(special) if special is not None else f32(float(q) + step * scale * max(size, 1e-3))
    assume(not 0.0 < abs(new) < np.finfo(f32).tiny)  # XLA's CPU backend flushes subnormals to zero
    out = float(STEP(q, new, lo, hi))
    assert lo <= out <= hi
    if lo <= new <= hi:
        assert out == new  # a step inside is Newton's own
        return
    slack, length = ROUNDOFF * size, abs(float(new) - float(q))
    if length <= 0.5 * slack:
        assert out == np.clip(new, lo, hi)  # round-off: onto the bracket
    elif not length < 2.0 * slack:  # NaN and inf too
        assert out == f32(0.5) * (lo + hi)  # a real step that leaves it bisects


def test_a_converged_iterate_at_the_bracket_end_is_kept():
    # The case that bisected: q is the bracket's low end and its last step lands an ulp below.
    q, hi = f32(0.05945419), f32(0.08078510)
    assert float(STEP(q, np.nextafter(q, f32(0.0)), q, hi)) == q
    assert float(STEP(hi, np.nextafter(hi, f32(1.0)), q, hi)) == hi
    # Far outside: the midpoint.
    assert float(STEP(q, f32(0.04), q, hi)) == f32(0.5) * (q + hi)


def test_a_root_at_zero_has_slack_too():
    # A wall contact's bracket starts at 0: a converged iterate there is kept, not bisected.
    tiny = f32(-1e-9)
    assert float(STEP(f32(0.0), tiny, f32(0.0), f32(0.2))) == 0.0


def test_a_long_step_past_the_far_end_bisects():
    # Clipping it onto the far end could make the solve cycle between the two ends.
    lo, hi = f32(1.0), f32(1.001)
    assert float(STEP(lo, hi + f32(1e-6), lo, hi)) == f32(0.5) * (lo + hi)

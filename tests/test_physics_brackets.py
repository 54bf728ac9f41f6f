"""seac_jax.physics.brackets: a Newton step kept inside the bracket that holds the root."""

from __future__ import annotations

import jax
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from seac_jax.physics.brackets import ROUNDOFF, bracketed_step

STEP = jax.jit(bracketed_step)
finite = st.floats(-1e3, 1e3, width=32)


@settings(max_examples=300, deadline=None)
@given(finite, finite, st.floats(0.0, 1.0), st.floats(-1e4, 1e4, width=32) | st.sampled_from([np.nan, np.inf, -np.inf]))
def test_the_next_iterate_stays_in_the_bracket(lo, width, where, new):
    hi = np.float32(lo + abs(width))
    lo = np.float32(lo)
    q = np.float32(lo + where * (hi - lo))
    out = float(STEP(q, np.float32(new), lo, hi))
    assert lo <= out <= hi
    if lo <= new <= hi:
        assert out == np.float32(new)  # a step inside is Newton's own
    slack = ROUNDOFF * abs(float(q))
    if not (lo - slack <= new <= hi + slack):
        assert out == np.float32(0.5) * (lo + hi)  # a step that leaves it bisects (NaN and inf too)


def test_a_converged_iterate_at_the_bracket_end_is_kept():
    # The case that bisected: q is the bracket's low end and its last step lands an ulp below.
    q, hi = np.float32(0.05945419), np.float32(0.08078510)
    below = np.nextafter(q, np.float32(0.0))
    assert float(STEP(q, below, q, hi)) == q
    above = np.nextafter(hi, np.float32(1.0))
    assert float(STEP(hi, above, q, hi)) == hi
    # Far outside: the midpoint.
    assert float(STEP(q, np.float32(0.04), q, hi)) == np.float32(0.5) * (q + hi)

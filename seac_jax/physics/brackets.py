"""``bracketed_step``: a Newton iterate kept inside the bracket that holds the root.

The event solvers (a phase's end in ``motion``, wall contacts in ``walls``, disc touches
in ``discs``) run a fixed or bounded number of Newton steps, each kept inside a bracket
[lo, hi] that shrinks as the iterates fall on either side of the root.
"""

from __future__ import annotations

import jax.numpy as jnp

# A step that leaves the bracket by at most this fraction of the iterate is round-off.
ROUNDOFF = 1e-5


def bracketed_step(q, new, lo, hi):
    """Newton's next iterate ``new`` from ``q`` inside [lo, hi]; bisect where it leaves by more than round-off."""
    # Once converged, q is itself an end of the bracket and its next step, of a few ulps,
    # can land just outside it: bisecting then would throw the converged q away for the
    # bracket's midpoint, in the last iteration too (an arc's end 7 ms off its time).
    # Such a step is clipped back onto the bracket instead.
    slack = ROUNDOFF * jnp.abs(q)
    inside = (new >= lo - slack) & (new <= hi + slack)
    return jnp.where(inside, jnp.clip(new, lo, hi), 0.5 * (lo + hi))

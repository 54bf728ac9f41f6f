"""``bracketed_step``: a Newton iterate kept inside the bracket that holds the root.

The event solvers (a phase's end in ``motion``, wall contacts in ``walls``, disc touches
in ``discs``) run a fixed or bounded number of Newton steps, each kept inside a bracket
[lo, hi] that shrinks as the iterates fall on either side of the root.
"""

from __future__ import annotations

import jax.numpy as jnp

# A step no longer than this fraction of the bracket's ends is round-off (about 84 float32
# ulps; the physics runs in float32).
ROUNDOFF = 1e-5


def bracketed_step(q, new, lo, hi):
    """Newton's next iterate ``new`` from ``q``, kept in [lo, hi]: bisect where a step of more than round-off leaves it."""
    # Once converged, q is itself an end of the bracket and its next step, of a few ulps,
    # can land just outside it: bisecting then would throw the converged q away for the
    # bracket's midpoint, in the last iteration too (docs/physics.md, "Newton steps that
    # threw their answer away"). Such a step is clipped back onto the bracket. The test is
    # on the step's length, not on how far it lands outside: a long step that overshoots
    # the far end bisects, or the solve could cycle between the two ends. The slack is
    # taken from the bracket's ends, not from q, so that a root at 0 has some too.
    slack = ROUNDOFF * jnp.maximum(jnp.abs(lo), jnp.abs(hi))
    inside = (new >= lo) & (new <= hi)
    small = jnp.abs(new - q) <= slack  # False for NaN
    return jnp.where(inside, new, jnp.where(small, jnp.clip(new, lo, hi), 0.5 * (lo + hi)))

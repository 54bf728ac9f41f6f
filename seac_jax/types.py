"""NamedTuples shared by the algorithms: what a step of experience holds."""

from __future__ import annotations

from typing import NamedTuple

import jax


class Transition(NamedTuple):
    """One environment transition, as stored in replay or a rollout."""

    obs: jax.Array
    """Observation before the action (11,)."""
    action: jax.Array
    """Normalised action in [-1, 1] (action_size,)."""
    reward: jax.Array
    """Reward of the step (unscaled)."""
    next_obs: jax.Array
    """Observation after the action; the terminal one when the task ended there."""
    terminated: jax.Array
    """1.0 on goal or crash: the value after it is 0. Not set at the time limit."""
    truncated: jax.Array
    """1.0 at the time limit: bootstrap from next_obs, but the episode restarts."""
    elapsed: jax.Array
    """Seconds the step lasted (for time-aware discounting)."""

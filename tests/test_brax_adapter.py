"""Brax's training wrappers compose with ``PointMassEnv`` (a Brax ``Env``, no adapter needed):
``brax.envs.wrappers.training.wrap`` resets and steps a batch under jit and matches our env."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.wrappers.training import wrap

from seac_jax.env import PointMassEnv
from tests.test_env import numeric_leaves
from tests.test_gymnax_adapter import P  # big discs: some episodes end before Brax's time limit

# Shorter than our own time limit: Brax's EpisodeWrapper sets truncation = 1 - done at its
# episode end, so a time limit the env reports itself would count as a termination.
EPISODE_LENGTH = P.max_steps - 1
N = 16


def test_brax_training_wrappers_reset_and_step_a_batch_like_our_env():
    env = PointMassEnv(P)
    wrapped = wrap(env, episode_length=EPISODE_LENGTH, action_repeat=1)
    # Brax's wrappers count batch axes from raw uint32 keys (shape (N, 2)).
    keys = jax.random.split(jax.random.PRNGKey(0), N)
    # Brax's wrappers compare float step counts with int32 lengths: standard promotion
    # for them (tests/conftest.py makes it strict).
    wrapped_reset, wrapped_step = jax.jit(wrapped.reset), jax.jit(wrapped.step)
    with jax.numpy_dtype_promotion("standard"):
        state = wrapped_reset(keys)
    ours = jax.vmap(env.reset)(keys)
    for a, b in zip(numeric_leaves(state.pipeline_state), numeric_leaves(ours.pipeline_state)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(state.obs, ours.obs)

    our_step = jax.jit(jax.vmap(env.step))
    actions = jax.random.uniform(jax.random.key(1), (EPISODE_LENGTH, N, 3), jnp.float32, -1.0, 1.0)
    first_episode = np.ones(N, bool)  # rows still in the episode both started with
    returns = np.zeros(N, np.float32)
    for t in range(EPISODE_LENGTH):
        with jax.numpy_dtype_promotion("standard"):
            state = wrapped_step(state, actions[t])
        ours = our_step(ours, actions[t])
        rows = first_episode
        returns += np.where(rows, np.asarray(ours.reward), 0.0)
        np.testing.assert_array_equal(np.asarray(state.reward)[rows], np.asarray(ours.reward)[rows])
        at_limit = t == EPISODE_LENGTH - 1
        ours_done = np.asarray(ours.done) > 0.5
        np.testing.assert_array_equal(np.asarray(state.done)[rows] > 0.5, (ours_done | at_limit)[rows])
        expected_truncation = ~ours_done & at_limit
        np.testing.assert_array_equal(np.asarray(state.info["truncation"])[rows] > 0.5, expected_truncation[rows])
        # Where the episode goes on the wrapped state is ours; where it ended, Brax's
        # AutoResetWrapper puts back the slot's first state.
        ended = rows & (ours_done | at_limit)
        going_on = rows & ~ended
        for a, b, first in zip(
            numeric_leaves(state.pipeline_state),
            numeric_leaves(ours.pipeline_state),
            numeric_leaves(state.info["first_pipeline_state"]),
        ):
            np.testing.assert_array_equal(a[going_on], b[going_on])
            np.testing.assert_array_equal(a[ended], first[ended])
        first_episode = going_on
    truncated = np.asarray(state.info["truncation"]) > 0.5
    # Some episodes ended early, some at the limit; Brax summed the latter's rewards as we did.
    assert 0 < truncated.sum() < N
    np.testing.assert_allclose(
        np.asarray(state.info["episode_metrics"]["sum_reward"])[truncated], returns[truncated], rtol=1e-6
    )

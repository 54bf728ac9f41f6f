"""The gymnax-style functional interface: our own reset and step under ``jax.jit``, the
auto-reset from the step's key, and ``jax.vmap`` over tasks and over env constants."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from seac_jax.adapters.gymnax import Box, GymnaxPointMass
from seac_jax.env import EnvParams, PointMassEnv
from tests.test_env import assert_close_leaves

# The adapter tests' constants (the other files import them, so that equal programs
# come from the session's compilation cache): big discs and short episodes give goals,
# crashes and time limits within a few steps.
P = EnvParams(substeps=2, max_steps=6, obstacle_radius=0.25, goal_radius=0.25, spawn_separation=0.02)
GX = GymnaxPointMass(P)
CORE = PointMassEnv(P)
N = 16

STEP = jax.jit(GX.step)
RESET = jax.jit(GX.reset)
CORE_STEP = jax.jit(CORE.step)
CORE_RESET = jax.jit(CORE.reset)
# Row i of a batched pytree; i traced, so one program serves every row.
ROW = jax.jit(lambda tree, i: jax.tree.map(lambda x: x[i], tree))


def test_spaces_and_default_params():
    assert GX.default_params == P
    assert GymnaxPointMass().default_params == EnvParams()
    assert GX.num_actions == 3 and GymnaxPointMass(fixed_duration=0.2).num_actions == 2
    obs_space, act_space = GX.observation_space(P), GX.action_space(P)
    assert obs_space == Box(-1.0, 1.0, (11,), jnp.float32)
    assert act_space == Box(-1.0, 1.0, (3,), jnp.float32)
    assert GymnaxPointMass(fixed_duration=0.2).action_space(P).shape == (2,)
    sample = act_space.sample(jax.random.key(0))
    assert sample.shape == (3,) and sample.dtype == jnp.float32
    assert bool(act_space.contains(sample))
    assert not bool(act_space.contains(sample + 2.0))
    assert not bool(act_space.contains(jnp.zeros(2)))
    obs, _ = RESET(jax.random.key(1), P)
    assert bool(obs_space.contains(obs))


def test_reset_and_step_are_our_own_then_auto_reset_from_the_step_key():
    key = jax.random.key(3)
    obs, state = RESET(key, P)
    ref = CORE_RESET(key)
    np.testing.assert_array_equal(obs, ref.obs)
    assert_close_leaves(state, ref.pipeline_state)
    actions = jax.random.uniform(jax.random.key(4), (3 * P.max_steps, 3), jnp.float32, -1.0, 1.0)
    ends = 0
    for i, action in enumerate(actions):
        step_key = jax.random.fold_in(key, i)
        obs, state, reward, terminated, truncated, info = STEP(step_key, state, action, P)
        ref = CORE_STEP(ref, action)
        np.testing.assert_allclose(reward, ref.reward, rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(info["final_obs"], ref.obs, rtol=1e-6, atol=1e-6)
        assert bool(truncated) == bool(ref.info["truncation"] > 0.5)
        assert bool(terminated) == (bool(ref.done > 0.5) and not bool(truncated))
        assert float(info["discount"]) == (0.0 if bool(terminated) else 1.0)
        if bool(ref.done > 0.5):
            # gymnax's auto-reset: the new task comes from the second half of the step key.
            ends += 1
            ref = CORE_RESET(jax.random.split(step_key)[1])
        np.testing.assert_allclose(obs, ref.obs, rtol=1e-6, atol=1e-6)
        assert_close_leaves(state, ref.pipeline_state)
    assert ends >= 3


def _batch(seed: int):
    """Fresh tasks, actions and step keys for N envs."""
    keys = jax.random.split(jax.random.key(seed), N)
    _, states = jax.vmap(RESET, in_axes=(0, None))(keys, P)
    actions = jax.random.uniform(jax.random.key(seed + 1), (N, 3), jnp.float32, -1.0, 1.0)
    return jax.random.split(jax.random.key(seed + 2), N), states, actions


def test_vmap_over_tasks_equals_one_task_at_a_time():
    keys, states, actions = _batch(5)
    batched = jax.jit(jax.vmap(GX.step, in_axes=(0, 0, 0, None)))
    flags = []
    for _ in range(P.max_steps):
        out = batched(keys, states, actions, P)
        for i in range(N):
            row = STEP(keys[i], ROW(states, i), actions[i], P)
            assert_close_leaves(ROW(out, i), row)
        flags.append(np.asarray(out[3]) | np.asarray(out[4]))
        states = out[1]
        keys = jax.vmap(lambda k: jax.random.split(k)[0])(keys)
    assert np.stack(flags).any()


def test_vmap_over_env_constants():
    keys, states, actions = _batch(7)
    masses = jnp.linspace(2.0, 40.0, N, dtype=jnp.float32)
    params = jax.vmap(lambda mass: P.replace(mass=mass))(masses)
    out = jax.jit(jax.vmap(GX.step))(keys, states, actions, params)
    for i in range(N):
        row_params = P.replace(mass=float(masses[i]))  # a Python float, as in P: one program
        row = STEP(keys[i], ROW(states, i), actions[i], row_params)
        assert_close_leaves(ROW(out, i), row)
    # The constants mattered: the same task and action under another mass went elsewhere.
    same = STEP(keys[0], ROW(states, 0), actions[0], P.replace(mass=float(masses[-1])))
    assert not np.allclose(np.asarray(out[5]["final_obs"][0]), np.asarray(same[5]["final_obs"]))

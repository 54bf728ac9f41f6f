"""Env batches split over devices give what one device gives; bad device requests fail clearly."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.devices import env_mesh, over_devices, shard_envs, use_cpu_cores
from seac_jax.env import PointMassEnv, auto_reset_batch

ENV = PointMassEnv()


def _rollout(states, steps=12):
    def body(s, _):
        # Full force toward the goal in short steps: tasks finish and fresh ones are drawn.
        to_goal = s.obs[:, 4:6] - s.obs[:, 0:2]
        actions = jnp.concatenate([jnp.full((s.obs.shape[0], 1), -0.8), jnp.clip(5.0 * to_goal, -1.0, 1.0)], axis=1)
        return auto_reset_batch(ENV, s, actions), s.done

    final, done = jax.lax.scan(body, states, None, steps)
    return final, done.T  # outputs lead with the env axis, as over_devices requires


# 64: plain vmap on each device; 512: the gathered path (256 per device; ~30 s to compile).
@pytest.mark.parametrize("num_envs", [64, pytest.param(512, marks=pytest.mark.slow)])
def test_sharded_rollout_equals_one_device(num_envs):
    assert len(jax.local_devices()) >= 2, "tests/conftest.py asks for 2 CPU devices"
    states = jax.vmap(ENV.reset)(jax.random.split(jax.random.key(3), num_envs))
    one, one_done = over_devices(_rollout, env_mesh(1))(states)
    mesh = env_mesh(2)
    two, two_done = over_devices(_rollout, mesh)(shard_envs(states, mesh))
    assert {d for leaf in jax.tree.leaves(two) for d in leaf.devices()} == set(mesh.devices.flat)
    assert float(jnp.sum(one_done)) > 0, "the rollout must finish some tasks so resets are compared too"
    np.testing.assert_array_equal(np.asarray(one_done), np.asarray(two_done))
    for a, b in zip(jax.tree.leaves(one.pipeline_state), jax.tree.leaves(two.pipeline_state), strict=True):
        if jnp.issubdtype(a.dtype, jax.dtypes.prng_key):
            a, b = jax.random.key_data(a), jax.random.key_data(b)
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(one.obs), np.asarray(two.obs), rtol=1e-5, atol=1e-5)


def test_bad_device_requests_name_the_value():
    n = len(jax.local_devices())
    with pytest.raises(ValueError, match=rf"devices={n + 1} must be in \[1, {n}\] \(the local devices"):
        env_mesh(n + 1)
    with pytest.raises(ValueError, match="divisible by 2 devices, got shape \\(3,\\)"):
        shard_envs(jnp.zeros(3), env_mesh(2))
    with pytest.raises(ValueError, match="got 0"):
        use_cpu_cores(0)


def test_use_cpu_cores_after_start_keeps_the_devices():
    # JAX has long started here: asking again changes nothing and says what there is.
    assert use_cpu_cores(7) == len(jax.local_devices())

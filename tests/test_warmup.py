"""SAC/SEAC warm-up: the uniform random actions it stores cover the whole action box."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from seac_jax.env_params import EnvParams
from seac_jax.configs import default_preset
from seac_jax.algos.sac import make_sac

NUM_ENVS = 8
WARMUP = 1024


def tiny(algo):
    return default_preset(
        algo, num_envs=NUM_ENVS, total_steps=2 * WARMUP, actor_widths=(8,), critic_widths=(8,), batch_size=16,
        buffer_size=WARMUP, warmup_steps=WARMUP, updates_per_step=1, eval_episodes=8, env=EnvParams(substeps=2),
    )


@pytest.mark.parametrize("algo, dims", [("seac", 3), ("sac", 2)])
def test_warmup_actions_are_uniform_over_the_action_box(algo, dims):
    config = tiny(algo)
    sac = make_sac(config)
    state = jax.jit(sac.init)(jax.random.key(0), config.hyperparams())
    state = jax.jit(sac.warmup)(state, config.hyperparams())
    assert int(state.replay.size) == WARMUP and int(state.env_steps) == WARMUP
    assert int(state.updates) == 0  # the warm-up only collects
    actions = np.asarray(state.replay.slots().action)
    assert actions.shape == (WARMUP, dims)
    assert np.all(actions >= -1.0) and np.all(actions <= 1.0)
    # Uniform on [-1, 1]: each dim reaches both ends (P(no draw below -0.95) = 0.975^1024
    # ~ 5e-12), has mean 0 (sd 0.018 here) and standard deviation 1/sqrt(3) (sd ~0.008).
    assert np.all(actions.min(axis=0) < -0.95), actions.min(axis=0)
    assert np.all(actions.max(axis=0) > 0.95), actions.max(axis=0)
    np.testing.assert_allclose(actions.mean(axis=0), 0.0, atol=0.08)
    np.testing.assert_allclose(actions.std(axis=0), 1.0 / np.sqrt(3.0), atol=0.04)
    # Each decile of [-1, 1] gets about a tenth of the draws (expected 102, sd ~10).
    for d in range(dims):
        counts, _ = np.histogram(actions[:, d], bins=10, range=(-1.0, 1.0))
        assert counts.min() > 60 and counts.max() < 150, (d, counts)
    # The dims are drawn independently (not one number copied into every dim), and the
    # envs and steps get different draws.
    corr = np.corrcoef(actions.T)
    assert np.all(np.abs(corr[np.triu_indices(dims, 1)]) < 0.15), corr
    assert len(np.unique(actions[:, 0])) > 0.99 * WARMUP

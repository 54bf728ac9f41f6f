"""Stable-Baselines3 (a real consumer of the Gymnasium adapter): its env checker, then PPO
and SAC train on ``gymnasium.make("seac_jax/PointMass-v0")`` and their policies predict."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.env_checker import check_env

from seac_jax.adapters.gymnasium_env import PointMassGymEnv
from tests.test_gymnax_adapter import P  # short episodes: SB3 meets time limits, crashes and goals

SMALL_NET = {"net_arch": [32, 32]}


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Torch on one thread: on two cores its thread pool and JAX's fight (SAC ran 9x slower)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _learn_then_predict(model, env) -> np.ndarray:
    """Train for 2 000 steps; the deterministic action for a fresh task, checked."""
    model.learn(total_timesteps=2000)
    assert model.num_timesteps >= 2000
    # Every episode SB3's Monitor saw ended at the time limit or before it.
    lengths = [episode["l"] for episode in model.ep_info_buffer]
    assert lengths and max(lengths) <= P.max_steps
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (3,) and env.action_space.contains(action.astype(np.float32))
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], action)
    assert env.step(action)[0].shape == (11,)
    return action


def test_sb3_env_checker_passes_without_warnings():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(PointMassGymEnv(P), warn=True)
    assert [str(w.message) for w in caught] == []


def test_ppo_learns_on_the_registered_env_then_predicts():
    env = gymnasium.make("seac_jax/PointMass-v0", params=P)
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=64, n_epochs=2, policy_kwargs=SMALL_NET, seed=0, device="cpu")
    _learn_then_predict(model, env)


@pytest.mark.slow
def test_sac_learns_then_predicts_the_same_after_save_and_load(tmp_path):
    env = gymnasium.make("seac_jax/PointMass-v0", params=P)
    # An update every 4 steps keeps the test short; SB3's defaults otherwise.
    model = SAC("MlpPolicy", env, learning_starts=200, batch_size=64, train_freq=4, policy_kwargs=SMALL_NET, seed=0, device="cpu")
    action = _learn_then_predict(model, env)
    model.save(tmp_path / "sac")
    loaded = SAC.load(tmp_path / "sac", env=env, device="cpu")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], action)

"""The usual mistakes get a clear error naming the bad value and what is allowed."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import pytest

from seac_jax import PointMassEnv, default_preset
from seac_jax.configs import config_from_json
from seac_jax.env_params import EnvParams

ELASTIC, FIXED = PointMassEnv(EnvParams(substeps=2)), PointMassEnv(EnvParams(substeps=2), fixed_duration=0.2)


@pytest.mark.parametrize(
    "env, action, error, needle",
    [
        (ELASTIC, jnp.zeros(2), ValueError, r"shape \(2,\): this env takes shape \(3,\) = \(duration, force_x, force_y\)"),
        (FIXED, jnp.zeros(3), ValueError, r"shape \(3,\): this env takes shape \(2,\) = \(force_x, force_y\)"),
        (ELASTIC, jnp.zeros((4, 3)), ValueError, r"a batch of actions\? use jax.vmap\(env.step\)"),
        (ELASTIC, jnp.zeros(3, bool), TypeError, "action dtype bool is not a real number type"),
        (ELASTIC, jnp.zeros(3, jnp.complex64), TypeError, "action dtype complex64"),
    ],
)
def test_a_wrong_action_is_named(env, action, error, needle):
    state = env.reset(jax.random.key(0))
    with pytest.raises(error, match=needle):
        env.step(state, action)


def test_a_batched_state_in_an_unbatched_call_is_named():
    states = jax.vmap(ELASTIC.reset)(jax.random.split(jax.random.key(0), 4))
    with pytest.raises(ValueError, match=r"batched state \(pos of shape \(4, 2\)\).*jax.vmap\(env.step\)"):
        ELASTIC.step(states, jnp.zeros((4, 3)))
    assert jax.vmap(ELASTIC.step)(states, jnp.zeros((4, 3))).reward.shape == (4,)  # the batched way works


def test_an_unknown_config_key_is_named_with_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown config fields \['bogus'\] for algo='seac'; valid ones: \['actor_lr'"):
        default_preset("seac", bogus=1)
    with pytest.raises(ValueError, match=r"unknown config fields \['lr'\] for algo='ppo'; valid ones: .*'learning_rate'"):
        config_from_json({**default_preset("ppo").to_json(), "lr": 1e-3})
    with pytest.raises(ValueError, match=r"unknown env fields \['weight'\]; EnvParams has \[.*'mass'"):
        config_from_json({**default_preset("sac").to_json(), "env": {"weight": 3.0}})


def test_a_bad_env_constant_is_named():
    # The env field alone is named, not the whole EnvParams.
    with pytest.raises(ValueError, match=r"^env.friction_coefficient=-0.1 must be in \[0.0, 10.0\]$"):
        default_preset("seac", env=EnvParams(friction_coefficient=-0.1)).validate()
    with pytest.raises(ValueError, match=r"^env.mass_range=\(30.0, 10.0\) must be None or \(low, high\) with low <= high"):
        default_preset("seac", env=EnvParams(mass_range=(30.0, 10.0))).validate()


def test_an_old_config_json_with_substeps_still_reads():
    old = default_preset("seac").to_json()
    del old["env"]
    old["substeps"] = 3
    assert config_from_json(old).env.substeps == 3


def test_the_gymnasium_adapter_names_a_bad_constant():
    gymnasium = pytest.importorskip("gymnasium")
    import seac_jax  # noqa: F401  (registers the ids)

    with pytest.raises(ValueError, match=r"unknown env constants \['weight'\]; EnvParams has \['world_half_size'"):
        gymnasium.make("seac_jax/PointMass-v0", weight=1.0)
    with pytest.raises(ValueError, match="bad env constant: mass=-1.0 must be a finite number > 0"):
        gymnasium.make("seac_jax/PointMass-v0", mass=-1.0)

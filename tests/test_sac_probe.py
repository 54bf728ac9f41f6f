"""SAC/SEAC probe of one update: the actor step raises Q under the critic it used, and the
temperature moves toward the target entropy."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.env_params import EnvParams
from seac_jax.configs import default_preset
from seac_jax.networks import GaussianPolicy, TwinQ
from seac_jax.replay import replay_add
from seac_jax.algos.sac import make_sac
from seac_jax.types import Transition

WIDTHS = (16,)
# The policy's raw log-std output is pinned far below the squash's range, so its std is
# exp(LOG_STD_MIN) ~ 0.007 and stays there (the squash's gradient is ~0): the sampled
# actions the actor loss differentiates are the deterministic ones to within 1%.
PINNED_RAW_LOG_STD = -20.0


def tiny(algo, target_entropy=None):
    # alpha ~ 0, so the actor objective is -Q alone; small learning rates, so one Adam step
    # (about lr * sign(gradient) per parameter) is a first-order descent step.
    return default_preset(
        algo, num_envs=8, total_steps=8 * 100, actor_widths=WIDTHS, critic_widths=WIDTHS, batch_size=32,
        buffer_size=64, warmup_steps=0, updates_per_step=1, actor_lr=1e-4, critic_lr=1e-4, alpha_lr=1e-3,
        lr_final_fraction=1.0, init_alpha=1e-6, target_entropy=target_entropy, eval_episodes=8, env=EnvParams(substeps=2),
    )


def pin_log_std(actor_params, action_dim):
    """Zero the output layer's log-std rows and set their bias to PINNED_RAW_LOG_STD."""
    layers = actor_params["params"]["MLP_0"]
    last = max(layers, key=lambda name: int(name.rsplit("_", 1)[1]))
    out = layers[last]
    assert out["bias"].shape == (2 * action_dim,)
    kernel = out["kernel"].at[:, action_dim:].set(0.0)
    bias = out["bias"].at[action_dim:].set(PINNED_RAW_LOG_STD)
    layers = {**layers, last: {"kernel": kernel, "bias": bias}}
    return {**actor_params, "params": {**actor_params["params"], "MLP_0": layers}}


def probe_state(sac, hp, key):
    """A fresh state whose replay holds one observation s0 (random actions, rewards and
    next observations), so every batch the update samples is s0 repeated."""
    k_init, k_obs, k_act, k_rew, k_next = jax.random.split(key, 5)
    state = sac.init(k_init, hp)
    n, d = state.replay.capacity, sac.env.action_size
    s0 = jax.random.uniform(k_obs, (11,), jnp.float32, -1.0, 1.0)
    data = Transition(
        obs=jnp.broadcast_to(s0, (n, 11)),
        action=jax.random.uniform(k_act, (n, d), jnp.float32, -1.0, 1.0),
        reward=jax.random.normal(k_rew, (n,)),
        next_obs=jax.random.uniform(k_next, (n, 11), jnp.float32, -1.0, 1.0),
        terminated=jnp.zeros((n,)),
        truncated=jnp.zeros((n,)),
        elapsed=jnp.full((n,), 0.2),
    )
    state = state.replace(replay=replay_add(state.replay, data), actor_params=pin_log_std(state.actor_params, d))
    return state, s0


@pytest.mark.parametrize("algo", ["seac", "sac"])
def test_one_update_moves_actor_toward_higher_q_and_alpha_toward_target(algo):
    config = tiny(algo)
    sac = make_sac(config)
    d = sac.env.action_size
    actor, critic = GaussianPolicy(WIDTHS, d), TwinQ(WIDTHS)
    hp = config.hyperparams()
    update = jax.jit(sac.update)
    make_probe = jax.jit(lambda key: probe_state(sac, hp, key))

    @jax.jit
    def q_of(critic_params, actor_params, obs):
        mean, log_std = actor.apply(actor_params, obs)
        return critic.apply(critic_params, obs, jnp.tanh(mean)).min(axis=-1), log_std

    for seed in range(3):
        state, s0 = make_probe(jax.random.key(seed))
        new, metrics = update(state, hp)
        # Q of the deterministic action before and after the actor step, both under the
        # critic the actor step used (the updated one).
        q_old, log_std = q_of(new.critic_params, state.actor_params, s0)
        q_new, _ = q_of(new.critic_params, new.actor_params, s0)
        np.testing.assert_allclose(np.asarray(log_std), -5.0, atol=1e-4)
        moved = max(float(jnp.max(jnp.abs(a - b))) for a, b in zip(jax.tree.leaves(new.actor_params), jax.tree.leaves(state.actor_params)))
        assert moved > 1e-5
        # First order, the step raises Q by ~lr * sum |dQ/dtheta| (~2e-4 here).
        assert float(q_new) > float(q_old), (seed, float(q_new), float(q_old))

        # The temperature: the policy's entropy (-mean log pi of its samples) is that of a
        # ~0.007-std squashed Gaussian, about -5 per dim, far from both targets.
        entropy = float(metrics.entropy)
        assert -8.0 * d < entropy < -3.0 * d, entropy
        for target, direction in ((0.0, 1.0), (-20.0 * d, -1.0)):
            hp_t = hp._replace(target_entropy=jnp.asarray(target, jnp.float32))
            new_t, _ = update(state, hp_t)
            change = float(new_t.log_alpha - state.log_alpha)
            # Entropy below the target: alpha grows; above: alpha shrinks (by ~alpha_lr).
            assert change * direction > 0.5 * config.alpha_lr, (target, entropy, change)

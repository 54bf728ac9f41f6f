"""The step plan: what total_steps becomes, the same in train() and make_train(), and the
learning-rate schedule ending at its final value on the run's last update."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from seac_jax.algos import make_train
from seac_jax.configs import default_preset
from seac_jax.loop import train
from seac_jax.plan import step_plan
from seac_jax.programs import run_keys
from tests.tiny import tiny_config


def test_default_plans():
    seac = step_plan(default_preset("seac"))
    # 10 warm-up steps of 1024 envs, then 5 850 iterations: 6 000 640 transitions for 6 M asked.
    assert (seac.warmup_iterations, seac.iterations, seac.chunk_iterations) == (10, 5850, 100)
    assert seac.env_steps == 6_000_640 and seac.total_updates == 5850 * 32
    ppo = step_plan(default_preset("ppo"))
    # 2 442 rollouts of 32 x 1024: 80 019 456 transitions for 80 M asked, the last chunk short.
    assert (ppo.iterations, ppo.chunk_iterations, ppo.chunks) == (2442, 64, 39)
    assert ppo.env_steps == 80_019_456 and ppo.chunk_after(64 * 38) == 10
    # Asked for 40 000 steps of 64 envs, a run collects 40 000 rounded up to one vectorised step.
    small = step_plan(default_preset("seac", num_envs=64, total_steps=40_000))
    assert 40_000 <= small.env_steps < 40_000 + 64
    # A log that ends before the plan's last step is a run stopped early (by its budget).
    assert not small.ended_early([]) and not small.ended_early([{"env_steps": small.env_steps}])
    assert small.ended_early([{"env_steps": small.env_steps - 64}])


@settings(max_examples=200, deadline=None)
@given(
    algo=st.sampled_from(["seac", "ppo"]),
    num_envs=st.integers(1, 4096),
    total_steps=st.integers(1, 10**8),
    warmup_steps=st.integers(0, 10**5),
    eval_every=st.integers(1, 10**7),
    unroll_length=st.integers(1, 64),
)
def test_a_run_collects_what_was_asked_within_one_iteration(algo, num_envs, total_steps, warmup_steps, eval_every, unroll_length):
    extra = dict(warmup_steps=warmup_steps) if algo == "seac" else dict(unroll_length=unroll_length, minibatches=1)
    plan = step_plan(default_preset(algo, num_envs=num_envs, total_steps=total_steps, eval_every=eval_every, **extra))
    if total_steps >= plan.warmup_steps:
        assert total_steps <= plan.env_steps < total_steps + plan.steps_per_iteration
    else:  # the warm-up alone is more than was asked: no training iteration
        assert plan.iterations == 0 and plan.env_steps == plan.warmup_steps
    assume(plan.chunks <= 20_000)  # walked chunk by chunk below: keep each example quick
    lengths, done = [], 0
    while done < plan.iterations:
        lengths.append(plan.chunk_after(done))
        done += lengths[-1]
    assert sum(lengths) == plan.iterations and len(lengths) == plan.chunks
    assert all(0 < n <= plan.chunk_iterations for n in lengths)


def _learning_rate(state) -> float:
    opt = state.critic_opt if hasattr(state, "critic_opt") else state.opt_state[1]
    return float(opt.hyperparams["learning_rate"])


@pytest.mark.parametrize("algo", ["seac", pytest.param("ppo", marks=pytest.mark.slow)])  # ppo: ~40 s
def test_train_and_make_train_apply_the_same_updates_and_end_the_schedule(algo):
    config = tiny_config(algo)
    plan = step_plan(config)
    assert plan.iterations % plan.chunk_iterations  # the last chunk is a short one
    looped, history = train(config, checkpoint_every=None)
    assert [line["env_steps"] for line in history][-1] == plan.env_steps
    whole, _ = jax.jit(make_train(config))(run_keys(config.seed)[0], config.hyperparams())
    assert int(looped.updates) == int(whole.updates) == plan.total_updates
    for a, b in zip(jax.tree.leaves(looped), jax.tree.leaves(whole), strict=True):
        if jax.dtypes.issubdtype(a.dtype, jax.dtypes.prng_key):
            a, b = jax.random.key_data(a), jax.random.key_data(b)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # The rate the last update ran at is exactly the final fraction of the base rate.
    base = config.critic_lr if algo == "seac" else config.learning_rate
    assert _learning_rate(looped) == pytest.approx(base * config.lr_final_fraction, rel=1e-6)

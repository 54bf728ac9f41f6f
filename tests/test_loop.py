"""The training loop: sinks see every line, a time budget stops at an evaluation, and seeds
vmapped in one program train as each seed alone."""

from __future__ import annotations

import jax
import numpy as np

from seac_jax.configs import default_preset
from seac_jax.loop import train
from seac_jax.plan import step_plan


class Recorder:
    """A sink that keeps what it was given."""

    def __init__(self):
        self.calls = []

    def open(self, history):
        self.calls.append(("open", len(history)))

    def write(self, line):
        self.calls.append(("write", line["env_steps"]))

    def close(self):
        self.calls.append(("close", None))


def test_seeds_sinks_and_budget():
    config = default_preset("sac", num_envs=8, total_steps=8 * 12, actor_widths=(16,), critic_widths=(16,),
                            batch_size=16, buffer_size=256, warmup_steps=32, updates_per_step=2, eval_every=32,
                            eval_episodes=8, substeps=2, seed=3)
    plan = step_plan(config)
    recorder = Recorder()
    # A zero budget stops at the first evaluation.
    states, history = train(config, seeds=[3, 4], budget_s=0.0, sinks=[recorder], checkpoint_every=None)
    first = plan.warmup_steps + plan.chunk_iterations * plan.steps_per_iteration
    assert [line["env_steps"] for line in history] == [first] and first < plan.env_steps
    assert recorder.calls == [("open", 0), ("write", first), ("close", None)]
    line = history[0]
    assert len(line["eval"]["success_rate"]) == 2 and len(line["critic_loss"]) == 2
    single, alone = train(config, budget_s=0.0, checkpoint_every=None)
    assert alone[0]["eval"]["episodes"] == line["eval"]["episodes"][0] == 8
    for a, b in zip(jax.tree.leaves(single.actor_params), jax.tree.leaves(states.actor_params), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b)[0], rtol=1e-4, atol=1e-5)
    other = jax.tree.leaves(states.actor_params)[0]
    assert not np.allclose(np.asarray(other[0]), np.asarray(other[1]))

"""The training loop: sinks see every line, a time budget or a success level stops at an evaluation, programs
are built once per config, and seeds vmapped in one program train as each seed alone."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from seac_jax.loop import train
from seac_jax.plan import step_plan
from seac_jax.programs import programs_for
from tests.tiny import tiny_config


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


def test_sinks_see_every_line_and_a_budget_stops_at_an_evaluation():
    config = tiny_config("seac")
    plan = step_plan(config)
    recorder = Recorder()
    _, history = train(config, sinks=[recorder], checkpoint_every=None)
    steps = [line["env_steps"] for line in history]
    assert steps[-1] == plan.env_steps and len(steps) == plan.chunks
    assert recorder.calls == [("open", 0)] + [("write", s) for s in steps] + [("close", None)]
    # A zero budget stops at the first evaluation; another seed reuses the same programs.
    assert programs_for(config) is programs_for(dataclasses.replace(config, seed=9))
    _, short = train(dataclasses.replace(config, seed=9), budget_s=0.0, checkpoint_every=None)
    assert [line["env_steps"] for line in short] == steps[:1]


def test_until_success_stops_at_the_first_evaluation_that_reaches_it():
    config = tiny_config("seac")
    # A goal disc wider than the arena: every episode ends at the goal at its first step.
    easy = dataclasses.replace(config, env=dataclasses.replace(config.env, goal_radius=3.0))
    _, full = train(easy, checkpoint_every=None)
    _, history = train(easy, until_success=1.0, checkpoint_every=None)
    assert len(full) == step_plan(config).chunks > 1
    assert [line["eval"]["success_rate"] for line in full] == [1.0] * len(full)
    assert [line["env_steps"] for line in history] == [full[0]["env_steps"]]
    # A level no evaluation reaches leaves the run to its end.
    _, normal = train(config, checkpoint_every=None)
    _, unreached = train(config, until_success=1.0, checkpoint_every=None)
    assert max(line["eval"]["success_rate"] for line in normal) < 1.0
    assert [line["env_steps"] for line in unreached] == [line["env_steps"] for line in normal]
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match=f"until_success={bad!r} must be a success rate in"):
            train(config, until_success=bad, checkpoint_every=None)


@pytest.mark.slow  # ~100 s: compiles the vmapped programs
def test_seeds_vmapped_in_one_program_train_as_each_seed_alone():
    config = tiny_config("sac", seed=3)
    states, history = train(config, seeds=[3, 4], checkpoint_every=None)
    line = history[-1]
    assert len(line["eval"]["success_rate"]) == 2 and len(line["critic_loss"]) == 2
    single, alone = train(config, checkpoint_every=None)
    assert [x["env_steps"] for x in alone] == [x["env_steps"] for x in history]
    for a, b in zip(jax.tree.leaves(single.actor_params), jax.tree.leaves(states.actor_params), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b)[0], rtol=1e-4, atol=1e-5)
    other = jax.tree.leaves(states.actor_params)[0]
    assert not np.allclose(np.asarray(other[0]), np.asarray(other[1]))

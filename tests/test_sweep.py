"""Sweeps in one program, for both trainer families: each member of a vmapped sweep trains as
its setting alone (env constants and hyperparameters alike), and a sweep interrupted by a
signal resumes bit-identically."""

from __future__ import annotations

import os
import signal

import jax
import numpy as np
import pytest

from seac_jax.checkpoint import IncompatibleCheckpointError
from seac_jax.experiment import run
from seac_jax.loop import TrainingInterrupted, train
from seac_jax.members import with_setting
from tests.tiny import tiny_config

pytestmark = pytest.mark.slow  # each compiles a vmapped sweep and the single runs beside it

CASES = {
    # env constants: the sweep's env runs the plain per-instance physics, the single run the
    # batched one, so they agree to float32 round-off grown by training.
    "seac": ({"alpha_energy": [0.5, 2.0], "mass": [20.0, 10.0]}, 3, 2e-3),
    # hyperparameters only: the env is shared and runs batched in both.
    "ppo": ({"learning_rate": [1e-3, 3e-4]}, 1, 1e-4),
}


@pytest.mark.parametrize("algo", list(CASES))
def test_each_member_trains_as_its_setting_alone(algo):
    sweep, member, tol = CASES[algo]
    config = tiny_config(algo)
    ex = run(config, seeds=[5, 6], sweep=sweep, episodes=16, checkpoint_every=None)
    assert len(ex.table) == 2 * np.prod([len(v) for v in sweep.values()])
    alone_config = ex.member_config(member)
    assert alone_config.seed == ex.members.labels()[member]["seed"]
    alone = run(alone_config, episodes=16, checkpoint_every=None)
    for a, b in zip(jax.tree.leaves(alone.states.actor_params), jax.tree.leaves(ex.state(member).actor_params), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=tol, atol=tol)
    # Another member did train differently (the setting or the seed reached the result).
    other = jax.tree.leaves(ex.state(0).actor_params)[0]
    assert not np.allclose(np.asarray(other), np.asarray(jax.tree.leaves(ex.state(member).actor_params)[0]))
    row, alone_row = ex.table[member], alone.table[0]
    assert row["episodes"] == alone_row["episodes"] == 16
    assert abs(row["mean_return"] - alone_row["mean_return"]) <= 1e-3 * max(1.0, abs(alone_row["mean_return"])) + 2.0


def test_a_sweep_stopped_by_a_signal_resumes_bit_identically(tmp_path):
    config = tiny_config("seac")
    sweep = {"alpha_time": [1.0, 3.0]}
    whole, _ = train(config, seeds=[0, 1], sweep=sweep, checkpoint_every=None)
    run_dir = str(tmp_path / "run")
    sent = []

    def interrupt_once(line):
        if not sent:
            sent.append(line["env_steps"])
            os.kill(os.getpid(), signal.SIGINT)  # as Ctrl-C: stop at this chunk's end, save

    with pytest.raises(TrainingInterrupted):
        train(config, seeds=[0, 1], sweep=sweep, run_dir=run_dir, log=interrupt_once)
    with pytest.raises(IncompatibleCheckpointError, match="seeds and sweep"):
        train(config, seeds=[0, 1], sweep={"alpha_time": [1.0, 2.0]}, run_dir=run_dir, resume=True)
    resumed, history = train(config, seeds=[0, 1], sweep=sweep, run_dir=run_dir, resume=True)
    assert history[0]["env_steps"] == sent[0]
    def host(x):
        return np.asarray(jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x)

    for a, b in zip(jax.tree.leaves(whole), jax.tree.leaves(resumed), strict=True):
        np.testing.assert_array_equal(host(a), host(b))
    assert with_setting(config, {"alpha_time": 3.0}).env.alpha_time == 3.0

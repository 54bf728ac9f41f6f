"""Data-parallel training (``seac_jax.data_parallel``): the layout of a train state, clear
refusals of layouts that cannot be, and N devices training as one.

Tolerance: a run on N devices sums its losses, gradients and statistics across devices in
another order than one device does, so float leaves may differ by rounding, and the
difference grows with the run; after the short runs here (up to a few hundred updates)
every float leaf of the final state is within 1e-3 of the one-device run's, relative to
the leaf's largest magnitude, and integer leaves and keys are equal (measured: <= 5e-6
after 20 updates on 4 devices, <= 5e-6 on 2, 2.1e-4 after 392 updates on two processes, within 1e-3 after 792). Whole members per device involve no sums across
devices. Longer runs drift further apart as any chaotic system does; they are the same
computation, not the same bits.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jax
import pytest

from benchmarks.fresh_process import with_cpu_devices
from seac_jax import train as train_module
from seac_jax.algos import make_algorithm
from seac_jax.data_parallel import layout_problem, mesh_over, state_shardings
from seac_jax.loop import train
from seac_jax.programs import run_keys
from tests.tiny import tiny_config

TOLERANCE = 1e-3


def _abstract_state(config, seeds=None):
    trainer = make_algorithm(config)
    key = run_keys(config.seed if seeds is None else seeds)[0]
    init = trainer.init if seeds is None else jax.vmap(trainer.init, in_axes=(0, None))
    return jax.eval_shape(init, key, config.hyperparams())


def _specs(shardings):
    flat, _ = jax.tree_util.tree_flatten_with_path(shardings)
    return {jax.tree_util.keystr(p): tuple(s.spec) for p, s in flat}


@pytest.mark.parametrize("algo", ["seac", "eppo"])
def test_envs_and_their_replay_are_split_everything_else_replicated(algo):
    config = tiny_config(algo)
    specs = _specs(state_shardings(_abstract_state(config), mesh_over(2)))
    for path, spec in specs.items():
        if path.startswith(".env_state"):
            assert spec == ("envs",), path
        elif path.startswith(".replay.data"):
            assert spec == (None, "envs"), path  # rows of num_envs transitions: the env axis is the second
        else:
            assert spec == (), path
    assert any(p.startswith(".env_state") for p in specs)


def test_members_go_whole_to_devices_when_their_count_divides():
    config = tiny_config("seac")
    by_member = _specs(state_shardings(_abstract_state(config, [0, 1]), mesh_over(2), members=2))
    assert set(by_member.values()) == {("envs",)}
    env_split = _specs(state_shardings(_abstract_state(config, [0, 1, 2]), mesh_over(2), members=3))
    assert env_split[".env_state.obs"] == (None, "envs") and env_split[".log_alpha"] == ()


def test_layouts_that_cannot_be_are_named():
    assert layout_problem(8, 1) is None and layout_problem(8, 2) is None
    assert layout_problem(6, 4, members=4) is None  # whole members per device
    assert "num_envs=6" in layout_problem(6, 4)
    assert "3 members" in layout_problem(6, 4, members=3)
    with pytest.raises(ValueError, match=r"devices=3 must be in \[1, 2\]"):
        mesh_over(3)
    with pytest.raises(ValueError, match="multiple of the 2 devices"):
        train(tiny_config("seac", num_envs=7, batch_size=7, buffer_size=7 * 32, warmup_steps=28), devices=2)


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--num-envs", "7"], "--num-envs 7 must be a multiple of the 2 devices (--devices)"),
        (["--devices", "3"], "--devices 3: JAX sees 2 device(s)"),
        (["--devices", "-1"], "--devices -1 must be 0 (all) or a positive multiple of the 1 processes"),
        (["--num-processes", "2"], "num_processes=2 needs --coordinator HOST:PORT"),
        (["--num-processes", "2", "--coordinator", "nohost"], "coordinator='nohost' must be HOST:PORT"),
        (["--num-processes", "2", "--process-id", "2", "--coordinator", "h:1"], "process_id=2 must be in [0, 1]"),
    ],
)
def test_bad_device_and_process_flags_exit_2_naming_the_value(flags, needle, tmp_path, capsys):
    argv = ["--num-envs", "8", "--devices", "2", "--run-dir", str(tmp_path / "run"), *flags]
    with pytest.raises(SystemExit) as exit_info:
        train_module.main(argv)
    assert exit_info.value.code == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


# In a process of its own: compiled beside the slow session's other programs, the mesh
# programs were followed by a segfault in XLA's executable serialization (twice, in CI).
@pytest.mark.slow  # ~5 min: compiles every program again for 2 devices
def test_two_devices_train_as_one_within_tolerance(tmp_path):
    out = tmp_path / "out.json"
    env = with_cpu_devices(2)
    proc = subprocess.run(
        [sys.executable, "-m", "tests.data_parallel_check", "2", str(out), str(tmp_path / "run")],
        capture_output=True, text=True, timeout=1200, env=env, cwd=os.path.dirname(os.path.dirname(__file__)),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(out.read_text())
    for algo in ("seac", "eppo"):
        r = results[algo]
        assert r["split"] and r["params_replicated"], r
        assert r["relative"] <= TOLERANCE and r["others_equal"], r
    assert results["members_over_devices"]["member_per_device"]
    assert results["members_over_devices"]["relative"] <= TOLERANCE and results["members_over_devices"]["others_equal"]
    assert results["checkpoint"] == {"relative": 0.0, "leaf": None, "others_equal": True}

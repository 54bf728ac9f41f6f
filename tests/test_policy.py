"""Exported policies: NumPy == JAX == training policy; safe loading; evaluate by hand."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax import evaluate as evaluate_module
from seac_jax import policy
from seac_jax.configs import default_preset
from seac_jax.normalization import stats_update
from seac_jax.algos.ppo import make_ppo
from seac_jax.rollout import EvalMetrics, reset_batch
from seac_jax.algos.sac import make_sac


def trained_like_state(algo):
    """A fresh train state with non-trivial weights (and statistics for PPO)."""
    if algo in ("seac", "sac"):
        cfg = default_preset(algo)
        trainer = make_sac(cfg)
    else:
        cfg = default_preset(algo)
        trainer = make_ppo(cfg)
    state = trainer.init(jax.random.key(1), cfg.hyperparams())
    # Scale the output layer up so actions spread over (-1, 1) instead of sitting near 0.
    params = jax.tree.map(lambda x: x * 30.0 if x.ndim == 2 and x.shape[1] <= 6 else x, state.actor_params)
    state = state.replace(actor_params=params)
    if hasattr(state, "obs_stats"):
        data = jax.random.normal(jax.random.key(2), (500, 11)) * 0.3 + 0.2
        state = state.replace(obs_stats=stats_update(state.obs_stats, data))
    return trainer, state


@pytest.mark.parametrize("algo", ["seac", "sac", "eppo"])
def test_numpy_jax_and_training_policy_agree(algo, tmp_path):
    trainer, state = trained_like_state(algo)
    path = str(tmp_path / "p.npz")
    policy.export(state, path)
    loaded = policy.load(path)
    obs = np.random.default_rng(0).uniform(-1, 1, (1000, 11)).astype(np.float32)
    reference = np.asarray(trainer.policy(state, jnp.asarray(obs)))
    assert reference.std() > 0.1  # the check is not on constant actions
    np.testing.assert_allclose(loaded.act(obs), reference, atol=2e-6)
    np.testing.assert_allclose(np.asarray(loaded.jax_act(jnp.asarray(obs))), reference, atol=2e-6)
    # One observation at a time (the onboard case) gives the same as the batch.
    np.testing.assert_allclose(loaded.act(obs[3]), reference[3], atol=2e-6)
    assert loaded.action_dim == (3 if algo in ("seac", "eppo") else 2)


def test_command_maps_actions_to_seconds_and_newtons(tmp_path):
    _, state = trained_like_state("seac")
    policy.export(state, str(tmp_path / "p.npz"))
    loaded = policy.load(str(tmp_path / "p.npz"))
    obs = np.zeros((5, 11), np.float32)
    a = loaded.act(obs)
    duration, force = loaded.command(obs)
    np.testing.assert_allclose(duration, 0.01 + 0.5 * (a[:, 0] + 1) * 0.99, rtol=1e-5)
    np.testing.assert_allclose(force, a[:, 1:] * 100.0, rtol=1e-5)


def test_file_is_small_and_holds_no_pickle(tmp_path):
    _, seac_state = trained_like_state("seac")
    _, sac_state = trained_like_state("sac")
    policy.export(seac_state, str(tmp_path / "seac.npz"))
    policy.export(sac_state, str(tmp_path / "sac.npz"))
    seac_bytes = (tmp_path / "seac.npz").stat().st_size
    sac_bytes = (tmp_path / "sac.npz").stat().st_size
    # (64, 64) nets: 5.1k parameters; the elastic head adds one output (65 floats).
    assert policy.load(str(tmp_path / "seac.npz")).param_bytes - policy.load(str(tmp_path / "sac.npz")).param_bytes == 65 * 4
    assert seac_bytes < 30_000 and sac_bytes < seac_bytes
    with np.load(tmp_path / "seac.npz", allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)


def test_load_rejects_other_files(tmp_path):
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a seac_jax policy"):
        policy.load(str(tmp_path / "other.npz"))
    meta = np.frombuffer(json.dumps({"format": "other/9"}).encode(), np.uint8)
    np.savez(tmp_path / "future.npz", __meta__=meta)
    with pytest.raises(ValueError, match="format 'other/9'"):
        policy.load(str(tmp_path / "future.npz"))


def test_evaluate_matches_a_hand_counted_case(tmp_path, capsys):
    # A policy that always commands the shortest step with zero force never moves: every
    # task times out after 500 steps of 0.01 s, and each step's reward is
    # -(distance to goal) - 1 (energy) - 0.01 (time).
    trainer, state = trained_like_state("seac")
    zeroed = jax.tree.map(jnp.zeros_like, state.actor_params)
    last = zeroed["params"]["MLP_0"]["Dense_2"]
    last["bias"] = last["bias"].at[0].set(-1e4)  # tanh -> -1: the shortest duration
    state = state.replace(actor_params=zeroed)
    path = str(tmp_path / "still.npz")
    policy.export(state, path)
    out = str(tmp_path / "eval.json")
    assert evaluate_module.main([path, "--episodes", "20", "--seed", "7", "--json", out]) == 0
    result = json.loads(open(out).read())
    tasks = reset_batch(trainer.env, jax.random.key(7), 20).pipeline_state
    distance = np.linalg.norm(np.asarray(tasks.pos) - np.asarray(tasks.goal), axis=1)
    assert result["success_rate"] == 0.0 and result["crash_rate"] == 0.0 and result["timeout_rate"] == 1.0
    assert result["median_control_steps"] == 500 and result["energy_per_task"] == pytest.approx(500.0)
    assert result["mean_task_time"] == pytest.approx(500 * 0.01, rel=1e-4)
    assert result["mean_return"] == pytest.approx(float(np.mean(-500 * (distance + 1.0 + 0.01))), rel=1e-4)
    assert result["param_bytes"] == policy.load(path).param_bytes
    # evaluate plays the tasks reset_batch draws from its seed (outcomes resets them itself).
    clearance = evaluate_module.path_clearance(*(np.asarray(x) for x in (tasks.pos, tasks.goal, tasks.obstacle)), 0.05)
    near = clearance < evaluate_module.NEAR_PATH_CLEARANCE
    assert result["near_path_tasks"] == pytest.approx(near.mean())
    assert result["other_crash_rate"] == 0.0 and result["near_path_crash_rate"] in (None, 0.0)
    assert result["crashes_by_step"] == []
    assert "success_rate" in capsys.readouterr().out


def test_path_clearance_closed_forms():
    start, goal = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    cases = [([0.5, 0.0], -0.05), ([0.3, 0.2], 0.15), ([0.5, -0.1], 0.05), ([1.3, 0.4], 0.45), ([-0.6, 0.8], 0.95)]
    for obstacle, expected in cases:
        assert evaluate_module.path_clearance(start, goal, np.array(obstacle), 0.05) == pytest.approx(expected)
    # The way back is the same segment; moving and turning the task changes nothing.
    rng = np.random.default_rng(0)
    s, g, o = rng.uniform(-1, 1, (3, 256, 2))
    c = evaluate_module.path_clearance(s, g, o, 0.05)
    assert np.allclose(c, evaluate_module.path_clearance(g, s, o, 0.05))
    turn = np.array([[0.6, -0.8], [0.8, 0.6]])
    assert np.allclose(c, evaluate_module.path_clearance(s @ turn + 0.3, g @ turn + 0.3, o @ turn + 0.3, 0.05))


def test_near_path_rates_count_by_hand():
    # Clearances on both sides of the 8 cm line; crashes among the near and the other tasks.
    clearance = np.array([-0.03, 0.0799, 0.08, 0.5, 0.01, 0.3])
    crashed = np.array([1.0, 0.0, 1.0, 0.0, 1.0, 0.0])
    metrics = EvalMetrics(*([crashed] * 7))
    rates = evaluate_module.near_path_rates(metrics, clearance)
    assert rates == {"near_path_tasks": 0.5, "near_path_crash_rate": 2 / 3, "other_crash_rate": 1 / 3}
    none_near = evaluate_module.near_path_rates(metrics, clearance + 1.0)
    assert none_near == {"near_path_tasks": 0.0, "near_path_crash_rate": None, "other_crash_rate": 0.5}


def test_crashes_are_counted_by_the_control_step_they_ended_in():
    crashed = np.array([1.0, 0.0, 1.0, 1.0, 0.0, 1.0])
    steps = np.array([1, 1, 3, 1, 7, 3], np.float32)  # float32, as the rollout counts them
    metrics = EvalMetrics(*([crashed] * 4), steps, crashed, crashed)
    assert evaluate_module.crashes_by_step(metrics) == [2, 0, 2]
    assert evaluate_module.crashes_by_step(metrics._replace(crashed=np.zeros(6))) == []


def test_evaluate_traces_and_bad_input(tmp_path, capsys):
    _, state = trained_like_state("sac")
    path = str(tmp_path / "p.npz")
    policy.export(state, path)
    out = str(tmp_path / "e.json")
    assert evaluate_module.main([path, "--episodes", "4", "--json", out, "--trace", "3"]) == 0
    traces = json.loads(open(str(tmp_path / "e_traces.json")).read())
    assert len(traces) == 3
    for t in traces:
        assert len(t["positions"]) == len(t["durations"]) == len(t["forces"]) >= 1
        assert all(d == pytest.approx(0.2) for d in t["durations"])
    for args, needle in ((["missing.npz"], "no policy at"), ([path, "--episodes", "0"], "--episodes=0")):
        with pytest.raises(SystemExit) as exc:
            evaluate_module.main(args)
        assert exc.value.code == 2
        assert needle in capsys.readouterr().err

"""The Gymnasium adapter: registration in either import order, check_env, seeding, equality
with the JAX env step by step, and the vector env's same-step autoreset against both
``jax.vmap(auto_reset_step)`` and Gymnasium's own ``SyncVectorEnv``."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from seac_jax.adapters import GYMNASIUM_IDS, register_gymnasium_envs
from seac_jax.adapters import gymnasium_env as adapter
from seac_jax.adapters.gymnasium_env import PointMassGymEnv, PointMassVectorEnv
from seac_jax.env import EnvParams, PointMassEnv, auto_reset_step
from tests.test_env import numeric_leaves

# The adapter tests share constants and the JAX env's jitted step: one program each.
from tests.test_gymnax_adapter import CORE_STEP, P

N = 8
ELASTIC, FIXED = GYMNASIUM_IDS


def _run_scripts(scripts: dict[str, str]) -> None:
    """Run each script in a fresh interpreter, side by side; each must exit 0."""
    procs = {
        name: subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for name, code in scripts.items()
    }
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, f"{name}:\n{out}\n{err}"


_CHECK_IDS = f"""
import gymnasium
from seac_jax.adapters.gymnasium_env import PointMassGymEnv, PointMassVectorEnv
elastic = gymnasium.make("{ELASTIC}").unwrapped
fixed = gymnasium.make("{FIXED}").unwrapped
assert isinstance(elastic, PointMassGymEnv) and elastic.action_space.shape == (3,)
assert isinstance(fixed, PointMassGymEnv) and fixed.action_space.shape == (2,)
assert fixed.core.fixed_duration == 0.2
vec = gymnasium.make_vec("{ELASTIC}", num_envs=3)
assert isinstance(vec, PointMassVectorEnv) and vec.num_envs == 3
"""


def test_ids_registered_in_either_import_order_and_seac_jax_imports_no_gymnasium():
    _run_scripts(
        {
            "seac_jax first": (
                "import sys, seac_jax\n"
                "for heavy in ('gymnasium', 'stable_baselines3', 'torch'):\n"
                "    assert heavy not in sys.modules, heavy\n" + _CHECK_IDS
            ),
            # Gymnasium's module:id form imports seac_jax (after gymnasium), which registers the ids.
            "gymnasium first": (
                f"import gymnasium\nassert '{ELASTIC}' not in gymnasium.registry\n"
                f"gymnasium.make('seac_jax:{FIXED}')\n" + _CHECK_IDS
            ),
        }
    )


def test_registering_again_keeps_the_ids_without_warnings():
    spec = gymnasium.spec(ELASTIC)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # Gymnasium warns when an id is overridden
        register_gymnasium_envs()
    assert gymnasium.spec(ELASTIC) == spec
    assert spec.vector_entry_point.endswith(":PointMassVectorEnv")
    assert spec.max_episode_steps is None  # the env truncates at its own max_steps


@pytest.mark.parametrize("env_id", [ELASTIC, FIXED])
def test_check_env_passes_without_warnings(env_id):
    env = gymnasium.make(env_id, params=P)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_make_passes_params_and_single_constants():
    assert gymnasium.make(ELASTIC, params=P).unwrapped.core.params == P
    assert gymnasium.make(ELASTIC, substeps=2, max_steps=6, mass=7.0).unwrapped.core.params == EnvParams(
        substeps=2, max_steps=6, mass=7.0
    )
    # A single constant overrides the same field of params.
    assert gymnasium.make(ELASTIC, params=P, mass=9.0).unwrapped.core.params == P.replace(mass=9.0)
    assert gymnasium.make_vec(ELASTIC, num_envs=2, params=P, mass=9.0).core.params == P.replace(mass=9.0)
    with pytest.raises(ValueError, match=r"unknown env constants \['no_such_constant'\]; EnvParams has"):
        gymnasium.make(ELASTIC, no_such_constant=1.0)


def test_float_constants_reach_the_physics_without_recompiling():
    action = np.array([-0.8, 1.0, 0.3], np.float32)
    light, heavy = PointMassGymEnv(P.replace(mass=5.0)), PointMassGymEnv(P)
    light_start = light.reset(seed=2)[0]
    light_obs = light.step(action)[0]
    programs = adapter._STEP_ONE._cache_size()
    np.testing.assert_array_equal(heavy.reset(seed=2)[0], light_start)  # the same task
    heavy_obs = heavy.step(action)[0]
    assert adapter._STEP_ONE._cache_size() == programs
    assert not np.allclose(light_obs, heavy_obs)


def test_seed_fixes_tasks_and_trajectories():
    env = PointMassGymEnv(P)
    actions = np.random.default_rng(0).uniform(-1, 1, (3, 3)).astype(np.float32)

    def episode(seed):
        out = [env.reset(seed=seed)[0]]
        out += [env.step(a)[0] for a in actions]
        return np.stack(out)

    np.testing.assert_array_equal(episode(3), episode(3))
    assert not np.array_equal(episode(3)[0], episode(4)[0])
    # Unseeded resets go on drawing from the seeded generator: new tasks, reproducibly.
    env.reset(seed=3)
    first, second = env.reset()[0], env.reset()[0]
    assert not np.array_equal(first, second)
    env.reset(seed=3)
    np.testing.assert_array_equal(env.reset()[0], first)


def _assert_step_matches(gym_out, ref_state):
    """A Gymnasium step result equals the JAX state it stands for."""
    obs, reward, terminated, truncated, info = gym_out
    truncation = bool(ref_state.info["truncation"] > 0.5)
    assert obs.dtype == np.float32 and obs.shape == (11,)
    np.testing.assert_allclose(obs, np.asarray(ref_state.obs), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(reward, float(ref_state.reward), rtol=1e-6, atol=1e-5)
    assert truncated == truncation
    assert terminated == (bool(ref_state.done > 0.5) and not truncation)
    assert info["reached_goal"] == bool(ref_state.metrics["reached_goal"] > 0.5)
    assert info["crashed"] == bool(ref_state.metrics["crashed"] > 0.5)
    assert info["control_steps"] == int(ref_state.metrics["control_steps"])


def test_trajectory_equals_the_jax_env_step():
    env = PointMassGymEnv(P)
    actions = np.random.default_rng(1).uniform(-1, 1, (P.max_steps, 3)).astype(np.float32)
    obs, _ = env.reset(seed=5)
    ref = env.state
    np.testing.assert_array_equal(obs, np.asarray(ref.obs))
    for i, action in enumerate(actions):
        out = env.step(action)
        ref = CORE_STEP(ref, jnp.asarray(action))
        _assert_step_matches(out, ref)
        if out[2] or out[3]:
            break
    # Run to the end: the last step is either a termination or the time limit, never both.
    assert out[2] != out[3]
    if out[3]:
        assert i == P.max_steps - 1


def test_crash_is_terminated_not_truncated():
    env = PointMassGymEnv(P)
    env.reset(seed=0)
    ps = env.state.pipeline_state
    # Start at rest beside the obstacle, on the side towards the world's centre, and push
    # into it for the longest step.
    side = -1.0 if float(ps.obstacle[0]) > 0 else 1.0
    start = ps.obstacle + jnp.array([side * (P.obstacle_radius + 0.05), 0.0], jnp.float32)
    env.state = env.state.replace(pipeline_state=ps.replace(pos=start))
    action = np.array([1.0, -side, 0.0], np.float32)
    ref = CORE_STEP(env.state, jnp.asarray(action))
    out = env.step(action)
    _assert_step_matches(out, ref)
    assert out[2] and not out[3] and out[4]["crashed"]
    assert out[1] < P.crash_reward + 1.0


def test_reset_refuses_options_and_step_needs_a_reset():
    env = PointMassGymEnv(P)
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.ones(1, bool)})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2, np.float32))


def test_render_draws_the_agent_where_it_is():
    env = PointMassGymEnv(P, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    x, y = np.asarray(env.state.pipeline_state.pos)
    col, row = int((x + 1) / 2 * 256), int((1 - y) / 2 * 256)
    np.testing.assert_array_equal(frame[min(row, 255), min(col, 255)], [40, 60, 220])
    with pytest.raises(ValueError, match="render_mode"):
        PointMassGymEnv(P, render_mode="human")


def _vector_env() -> PointMassVectorEnv:
    venv = gymnasium.make_vec(ELASTIC, num_envs=N, params=P)
    assert isinstance(venv, PointMassVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    return venv


def _random_actions(steps: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (steps, N, 3)).astype(np.float32)


def test_vector_env_equals_vmapped_auto_reset_step():
    venv = _vector_env()
    core = PointMassEnv(P)
    ref_step = jax.jit(jax.vmap(lambda state, action: auto_reset_step(core, state, action)))
    obs, info = venv.reset(seed=0)
    assert obs.shape == (N, 11) and info["_control_steps"].all()
    ref = venv.states
    seen = {"terminated": 0, "truncated": 0}
    for actions in _random_actions(3 * P.max_steps, seed=2):
        obs, reward, terminated, truncated, info = venv.step(actions)
        ref = ref_step(ref, jnp.asarray(actions))
        for a, b in zip(numeric_leaves(venv.states), numeric_leaves(ref)):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(obs, np.asarray(ref.obs), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(reward, np.asarray(ref.reward), rtol=1e-6, atol=1e-5)
        ended = np.asarray(ref.done) > 0.5
        np.testing.assert_array_equal(truncated, np.asarray(ref.info["truncation"]) > 0.5)
        np.testing.assert_array_equal(terminated, ended & ~truncated)
        seen["terminated"] += int(terminated.sum())
        seen["truncated"] += int(truncated.sum())
        if not ended.any():
            assert "final_obs" not in info and "final_info" not in info
            continue
        np.testing.assert_array_equal(info["_final_obs"], ended)
        np.testing.assert_array_equal(info["_final_info"], ended)
        for i in range(N):
            if ended[i]:
                np.testing.assert_allclose(info["final_obs"][i], np.asarray(ref.info["final_obs"][i]), rtol=1e-6, atol=1e-6)
                assert info["final_info"]["control_steps"][i] == int(ref.metrics["control_steps"][i])
                assert info["control_steps"][i] == 0  # the new task's info
            else:
                assert info["final_obs"][i] is None
    assert seen["terminated"] > 0 and seen["truncated"] > 0


_FINAL_KEYS = {"final_obs", "_final_obs", "final_info", "_final_info"}


def test_vector_env_is_gymnasiums_same_step_layout():
    # Gymnasium's SyncVectorEnv in same-step mode over our single envs, started from the
    # same tasks, must give what ours gives: values, keys, dtypes and masks. A row whose
    # episode ended gets a different next task in each (other keys), so rows are compared
    # until their first end, layouts throughout.
    venv = _vector_env()
    sync = SyncVectorEnv([lambda: PointMassGymEnv(P) for _ in range(N)], autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=1)
    sync.reset(seed=1)
    for i, sub in enumerate(sync.envs):
        sub.state = jax.tree.map(lambda x, i=i: x[i], venv.states)
    live = np.ones(N, bool)
    for actions in _random_actions(P.max_steps, seed=3):
        ours, theirs = venv.step(actions), sync.step(actions)
        ended = ours[2] | ours[3]
        for a, b in zip(ours[:4], theirs[:4]):
            assert a.dtype == b.dtype and a.shape == b.shape
        # An ended row shows its new task, drawn from other keys in each.
        np.testing.assert_allclose(ours[0][live & ~ended], theirs[0][live & ~ended], rtol=1e-6, atol=1e-6)
        for a, b in zip(ours[1:4], theirs[1:4]):
            np.testing.assert_allclose(a[live], b[live], rtol=1e-6, atol=1e-5)
        info, their_info = ours[4], theirs[4]
        for result, ends in ((info, ended), (their_info, theirs[2] | theirs[3])):
            assert all((key in result) == bool(ends.any()) for key in _FINAL_KEYS)
        assert sorted(set(info) - _FINAL_KEYS) == sorted(set(their_info) - _FINAL_KEYS)
        for key in set(info) - _FINAL_KEYS:
            assert info[key].dtype == their_info[key].dtype, key
            np.testing.assert_allclose(info[key][live], their_info[key][live], rtol=1e-6, atol=1e-6, err_msg=key)
        if (ended & live).any():
            for mask in ("_final_obs", "_final_info"):
                np.testing.assert_array_equal(info[mask][live], their_info[mask][live])
            final, their_final = info["final_info"], their_info["final_info"]
            assert sorted(final) == sorted(their_final)
            for key, value in final.items():
                assert value.dtype == their_final[key].dtype, key
                np.testing.assert_allclose(value[live], their_final[key][live], rtol=1e-6, atol=1e-6, err_msg=key)
            for i in np.flatnonzero(ended & live):
                np.testing.assert_allclose(info["final_obs"][i], their_info["final_obs"][i], rtol=1e-6, atol=1e-6)
        live &= ~ended
    assert not live.any()  # every row reached its end within max_steps


def test_vector_seed_fixes_tasks():
    venv = _vector_env()
    first = venv.reset(seed=7)[0]
    np.testing.assert_array_equal(venv.reset(seed=7)[0], first)
    assert not np.array_equal(venv.reset(seed=8)[0], first)
    assert len({row.tobytes() for row in first}) == N  # a different task in every env

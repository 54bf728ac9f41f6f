"""PointMassEnv: Brax API, resets, rewards, termination vs truncation, batching."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env
from hypothesis import given, settings
from hypothesis import strategies as st

from seac_jax.env import EnvParams, EnvState, PointMassEnv, auto_reset_batch, auto_reset_step, sample_task

P = EnvParams()
ENV = PointMassEnv()
FIXED = PointMassEnv(fixed_duration=0.2)
STEP = jax.jit(ENV.step)
RESET = jax.jit(ENV.reset)


def make_state(env, pos, vel=(0.0, 0.0), goal=(0.5, 0.5), obstacle=(-0.5, -0.5)):
    s = env.reset(jax.random.key(0))
    ps = s.pipeline_state.replace(
        pos=jnp.asarray(pos, jnp.float32),
        vel=jnp.asarray(vel, jnp.float32),
        goal=jnp.asarray(goal, jnp.float32),
        obstacle=jnp.asarray(obstacle, jnp.float32),
    )
    return s.replace(pipeline_state=ps)


def action_for(duration, force):
    """Normalised elastic action for a duration (s) and force (N)."""
    a0 = 2 * (duration - P.min_duration) / (P.max_duration - P.min_duration) - 1
    return jnp.array([a0, force[0] / P.force_limit, force[1] / P.force_limit], jnp.float32)


def test_brax_api_and_sizes():
    assert isinstance(ENV, Env)
    assert ENV.observation_size == 11 and ENV.action_size == 3
    assert FIXED.observation_size == 11 and FIXED.action_size == 2
    s = RESET(jax.random.key(1))
    assert isinstance(s.pipeline_state, EnvState)
    assert s.obs.shape == (11,)
    for name in ("reached_goal", "crashed", "control_steps", "task_time", "energy"):
        assert name in s.metrics
    assert float(s.info["truncation"]) == 0.0 and float(s.done) == 0.0


def test_fixed_duration_must_be_in_range():
    with pytest.raises(ValueError, match="fixed_duration=5.0"):
        PointMassEnv(fixed_duration=5.0)


def test_spawn_rules_over_many_resets():
    keys = jax.random.split(jax.random.key(2), 20000)
    start, goal, obstacle = jax.jit(jax.vmap(sample_task, in_axes=(None, 0)))(P, keys)
    start, goal, obstacle = map(np.asarray, (start, goal, obstacle))
    for x in (start, goal, obstacle):
        assert np.all(np.abs(x) <= P.world_half_size)
    sep = P.spawn_separation
    assert np.all(np.linalg.norm(start - obstacle, axis=1) >= P.obstacle_radius + sep - 1e-6)
    assert np.all(np.linalg.norm(start - goal, axis=1) >= P.goal_radius + sep - 1e-6)
    assert np.all(np.linalg.norm(goal - obstacle, axis=1) >= P.goal_radius + P.obstacle_radius + sep - 1e-6)
    # Uniform over the world: quartiles of each coordinate near -0.5, 0, 0.5.
    for x in (start, goal, obstacle):
        np.testing.assert_allclose(np.quantile(x, [0.25, 0.5, 0.75]), [-0.5, 0.0, 0.5], atol=0.03)
    # Tasks differ from key to key.
    assert len(np.unique(start[:, 0])) > 19000


def test_reset_zeroes_motion_and_history():
    s = RESET(jax.random.key(3))
    ps = s.pipeline_state
    np.testing.assert_array_equal(np.asarray(ps.vel), 0.0)
    np.testing.assert_array_equal(np.asarray(ps.last_force), 0.0)
    assert float(ps.last_duration) == 0.0 and int(ps.control_steps) == 0


def test_observation_layout():
    s = make_state(ENV, (0.2, -0.4), vel=(1.0, -0.5))
    s = STEP(s, action_for(0.3, (50.0, -20.0)))
    ps = s.pipeline_state
    expected = np.concatenate(
        [
            ps.pos,
            ps.obstacle,
            ps.goal,
            np.asarray(ps.vel) / P.max_speed,
            [0.3 / P.max_duration],
            np.array([50.0, -20.0]) / P.force_limit,
        ]
    )
    np.testing.assert_allclose(np.asarray(s.obs), expected, atol=1e-5)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.floats(), st.just(float("nan")), st.just(float("inf"))), min_size=3, max_size=3))
def test_no_action_makes_state_non_finite(raw):
    s = make_state(ENV, (0.9, -0.9), vel=(1.5, -1.0))
    for _ in range(3):
        s = STEP(s, jnp.asarray(raw, jnp.float32))
    leaves = jax.tree.leaves((s.pipeline_state.pos, s.pipeline_state.vel, s.obs, s.reward))
    assert all(np.all(np.isfinite(np.asarray(x))) for x in leaves)
    assert np.all(np.abs(np.asarray(s.obs)) <= 1.0 + 1e-6)


def test_out_of_range_actions_are_clipped():
    big = STEP(make_state(ENV, (0.0, 0.0)), jnp.array([7.0, 9.0, -9.0]))
    edge = STEP(make_state(ENV, (0.0, 0.0)), jnp.array([1.0, 1.0, -1.0]))
    np.testing.assert_array_equal(np.asarray(big.obs), np.asarray(edge.obs))
    nan = STEP(make_state(ENV, (0.0, 0.0)), jnp.array([jnp.nan, jnp.inf, 0.0]))
    zero_dur = P.min_duration + 0.5 * (P.max_duration - P.min_duration)
    assert abs(float(nan.pipeline_state.last_duration) - zero_dur) < 1e-6
    assert float(nan.pipeline_state.last_force[0]) == 0.0


def test_swept_crash_through_obstacle():
    # 2 m/s through an obstacle 0.5 m ahead in a 1 s step: the end point is past the
    # obstacle, but the path crosses it, so the step is a crash that ends at contact.
    s = make_state(ENV, (-0.5, 0.0), vel=(2.0, 0.0), obstacle=(0.0, 0.0), goal=(0.8, 0.8))
    out = STEP(s, action_for(1.0, (100.0, 0.0)))
    assert float(out.metrics["crashed"]) == 1.0 and float(out.done) == 1.0
    assert float(out.info["truncation"]) == 0.0
    x = float(out.pipeline_state.pos[0])
    assert abs(x - (-P.obstacle_radius)) < 1e-4
    # Contact after 0.45 m at 2 m/s.
    assert abs(float(out.metrics["elapsed"]) - 0.225) < 2e-3
    assert abs(float(out.reward) - (P.crash_reward - P.energy_per_step - float(out.metrics["elapsed"]))) < 1e-4


def test_grazing_miss_is_not_a_crash():
    s = make_state(ENV, (-0.5, 0.06), vel=(2.0, 0.0), obstacle=(0.0, 0.0), goal=(0.8, 0.8))
    out = STEP(s, action_for(0.5, (60.0, 0.0)))
    assert float(out.metrics["crashed"]) == 0.0


def test_goal_counts_at_end_of_step_only_by_default():
    # A path through the goal that ends beyond it: not reached by default...
    s = make_state(ENV, (-0.5, 0.0), vel=(2.0, 0.0), goal=(0.0, 0.0), obstacle=(0.0, 0.8))
    out = STEP(s, action_for(0.5, (100.0, 0.0)))
    assert float(out.metrics["reached_goal"]) == 0.0
    # ...but with goal_on_path any touch counts, and the step ends there.
    env = PointMassEnv(P.replace(goal_on_path=True))
    out = jax.jit(env.step)(make_state(env, (-0.5, 0.0), vel=(2.0, 0.0), goal=(0.0, 0.0), obstacle=(0.0, 0.8)), action_for(0.5, (100.0, 0.0)))
    assert float(out.metrics["reached_goal"]) == 1.0
    assert abs(float(out.pipeline_state.pos[0]) + P.goal_radius) < 1e-4


def test_earlier_event_along_path_wins():
    env = PointMassEnv(P.replace(goal_on_path=True))
    step = jax.jit(env.step)
    a = action_for(1.0, (100.0, 0.0))
    first_obstacle = step(make_state(env, (-0.8, 0.0), vel=(2.0, 0.0), obstacle=(-0.3, 0.0), goal=(0.3, 0.0)), a)
    assert float(first_obstacle.metrics["crashed"]) == 1.0
    assert float(first_obstacle.metrics["reached_goal"]) == 0.0
    first_goal = step(make_state(env, (-0.8, 0.0), vel=(2.0, 0.0), obstacle=(0.3, 0.0), goal=(-0.3, 0.0)), a)
    assert float(first_goal.metrics["reached_goal"]) == 1.0
    assert float(first_goal.metrics["crashed"]) == 0.0


def test_reward_arithmetic():
    # Landing on the goal: +100 - energy - elapsed.
    s = make_state(ENV, (0.0, 0.0), goal=(0.0, 0.0), obstacle=(0.5, 0.5))
    out = STEP(s, action_for(0.4, (0.0, 0.0)))
    assert float(out.metrics["reached_goal"]) == 1.0
    assert abs(float(out.reward) - (100.0 - 1.0 - 0.4)) < 1e-5
    # Otherwise: -distance after the step - energy - elapsed, with the weights applied.
    params = P.replace(alpha_task=2.0, alpha_energy=3.0, alpha_time=0.5, energy_per_step=1.5)
    env = PointMassEnv(params)
    s = make_state(env, (0.0, 0.0), goal=(0.3, 0.4), obstacle=(-0.5, -0.5))
    out = env.step(s, action_for(0.25, (0.0, 0.0)))
    assert abs(float(out.reward) - (2.0 * -0.5 - 3.0 * 1.5 - 0.5 * 0.25)) < 1e-5
    assert abs(float(out.metrics["energy"]) - 1.5) < 1e-6


def test_time_limit_truncation_at_max_steps():
    params = P.replace(max_steps=500)
    env = PointMassEnv(params)
    step = jax.jit(env.step)
    s = make_state(env, (0.0, 0.0), goal=(0.8, 0.8), obstacle=(-0.8, -0.8))
    idle = action_for(P.min_duration, (0.0, 0.0))
    for i in range(1, 501):
        s = step(s, idle)
        if i < 500:
            assert float(s.done) == 0.0, i
    assert float(s.done) == 1.0 and float(s.info["truncation"]) == 1.0
    assert int(s.pipeline_state.control_steps) == 500
    assert abs(float(s.metrics["task_time"]) - 500 * P.min_duration) < 1e-4


def test_goal_on_last_step_is_termination_not_truncation():
    env = PointMassEnv(P.replace(max_steps=1))
    s = make_state(env, (0.0, 0.0), goal=(0.0, 0.0), obstacle=(0.5, 0.5))
    out = env.step(s, action_for(0.1, (0.0, 0.0)))
    assert float(out.done) == 1.0 and float(out.info["truncation"]) == 0.0


def test_step_is_a_no_op_once_done():
    s = make_state(ENV, (0.0, 0.0), goal=(0.0, 0.0), obstacle=(0.5, 0.5))
    done = STEP(s, action_for(0.1, (0.0, 0.0)))
    again = STEP(done, action_for(1.0, (100.0, 100.0)))
    np.testing.assert_array_equal(np.asarray(again.pipeline_state.pos), np.asarray(done.pipeline_state.pos))
    assert float(again.done) == 1.0 and float(again.reward) == 0.0


def test_fixed_rate_variant_lasts_fixed_duration():
    step = jax.jit(FIXED.step)
    s = make_state(FIXED, (0.0, 0.0), goal=(0.9, 0.9), obstacle=(-0.9, -0.9))
    for _ in range(3):
        s = step(s, jnp.array([0.8, 0.3]))
        assert abs(float(s.metrics["elapsed"]) - 0.2) < 1e-6
        assert abs(float(s.obs[8]) - 0.2) < 1e-6
        np.testing.assert_allclose(np.asarray(s.pipeline_state.last_force), [80.0, 30.0], atol=1e-4)
    assert abs(float(s.metrics["task_time"]) - 0.6) < 1e-5


def goal_seeking(obs):
    d = obs[4:6] - obs[0:2]
    return jnp.concatenate([jnp.full((1,), -0.7), jnp.clip(3.0 * d, -1.0, 1.0)])


def rollout_batch(env, keys, steps):
    states = jax.vmap(env.reset)(keys)

    def body(s, _):
        s = jax.vmap(auto_reset_step, in_axes=(None, 0, 0))(env, s, jax.vmap(goal_seeking)(s.obs))
        return s, (s.obs, s.done, s.info["final_obs"], s.info["truncation"], s.pipeline_state.goal)

    return jax.lax.scan(body, states, None, steps)


def numeric_leaves(tree):
    """Leaves as NumPy arrays, PRNG keys as their raw data."""
    out = []
    for x in jax.tree.leaves(tree):
        if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
            x = jax.random.key_data(x)
        out.append(np.asarray(x))
    return out


def assert_close_leaves(a, b):
    """Discrete leaves (keys, counters, flags) equal, floats to float32 round-off (batched physics vs one body)."""
    for x, y in zip(numeric_leaves(a), numeric_leaves(b), strict=True):
        if np.issubdtype(x.dtype, np.floating):
            np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-5)
        else:
            np.testing.assert_array_equal(x, y)


def test_jit_vmap_step_equals_python_loop():
    keys = jax.random.split(jax.random.key(4), 6)
    states = jax.vmap(ENV.reset)(keys)
    actions = jax.random.uniform(jax.random.key(5), (6, 3), minval=-1, maxval=1)
    batched = jax.jit(jax.vmap(ENV.step))(states, actions)
    for i in range(6):
        single = STEP(jax.tree.map(lambda x: x[i], states), actions[i])
        for a, b in zip(numeric_leaves(single), numeric_leaves(jax.tree.map(lambda x: x[i], batched))):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_determinism_for_a_fixed_key():
    keys = jax.random.split(jax.random.key(6), 8)
    run = jax.jit(lambda k: rollout_batch(ENV, k, 40))
    a, b = run(keys), run(keys)
    for x, y in zip(numeric_leaves(a), numeric_leaves(b)):
        np.testing.assert_array_equal(x, y)


def test_auto_reset_gives_fresh_tasks_and_keeps_final_obs():
    keys = jax.random.split(jax.random.key(7), 16)
    _, (obs, done, final_obs, trunc, goal) = jax.jit(lambda k: rollout_batch(ENV, k, 60))(keys)
    obs, done, final_obs, goal = map(np.asarray, (obs, done, final_obs, goal))
    assert done.sum() > 16  # episodes finish and restart
    t, i = np.nonzero(done[1:] > 0.5)
    t = t + 1
    # The state returned by a finishing step holds a new task: new goal, zero
    # velocity and history (goal[t - 1] is the goal of the task that finished).
    assert np.all(np.any(goal[t, i] != goal[t - 1, i], axis=-1))
    np.testing.assert_array_equal(obs[t, i, 6:11], 0.0)
    # final_obs is the terminal observation of the finished task, not the new one.
    assert np.all(np.any(final_obs[t, i] != obs[t, i], axis=-1))
    # Successive tasks in one slot differ (not Brax's replay of the first state).
    slot_goals = [goal[t[i == j], j] for j in range(16)]
    assert all(len(np.unique(g[:, 0])) == len(g) for g in slot_goals if len(g) > 1)


def test_no_retracing_on_repeated_calls():
    step = jax.jit(jax.vmap(ENV.step))
    states = jax.vmap(ENV.reset)(jax.random.split(jax.random.key(8), 4))
    for i in range(5):
        states = step(states, jnp.full((4, 3), 0.1 * i, jnp.float32))
    assert step._cache_size() == 1


# auto_reset_step applied to each env on its own, in turn (lax.map: a scan over the envs,
# so the one-env code runs, not its batched version): the per-instance semantics.
ONE_ENV_AT_A_TIME = jax.jit(lambda s, a: jax.lax.map(lambda sa: auto_reset_step(ENV, *sa), (s, a)))


@pytest.mark.parametrize("max_resets", [None, 1, 64])
def test_vmapped_auto_reset_equals_one_env_at_a_time(max_resets):
    # Over a 40-step trajectory of 64 envs (many tasks finish and are reset), each batched
    # step equals auto_reset_step applied to each env alone: discrete leaves (keys,
    # counters, done flags, fresh tasks) exactly, floats to float32 round-off (the batched
    # physics is compiled separately). None: jax.vmap(auto_reset_step), which runs
    # auto_reset_batch (2 resets a pass at 64 envs); max_resets=1 takes several passes
    # whenever envs finish together, 64 always one.
    states = jax.vmap(ENV.reset)(jax.random.split(jax.random.key(9), 64))
    if max_resets is None:
        batch_fn = lambda s, a: jax.vmap(auto_reset_step, in_axes=(None, 0, 0))(ENV, s, a)  # noqa: E731
    else:
        batch_fn = lambda s, a: auto_reset_batch(ENV, s, a, max_resets=max_resets)  # noqa: E731

    def body(s, _):
        a = jax.vmap(goal_seeking)(s.obs)
        nxt = batch_fn(s, a)
        return nxt, (s, a, nxt)

    _, (before, actions, after) = jax.jit(lambda s: jax.lax.scan(body, s, None, 40))(states)
    assert int(after.done.sum()) > 0 and int(after.done.sum(axis=1).max()) > 1
    for t in range(0, 40, 3):
        at = lambda tree: jax.tree.map(lambda x: x[t], tree)  # noqa: E731
        for x, y in zip(numeric_leaves(ONE_ENV_AT_A_TIME(at(before), actions[t])), numeric_leaves(at(after))):
            if np.issubdtype(x.dtype, np.floating):
                np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-5)
            else:
                np.testing.assert_array_equal(x, y)

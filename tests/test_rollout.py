"""env_step_batch on a real env: one batched step in which a goal, a crash, a time limit
and an ordinary move happen together, checked against env.step alone."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.env import EnvParams, PointMassEnv, observe
from seac_jax.rollout import env_step_batch

MAX_STEPS = 20
PARAMS = EnvParams(max_steps=MAX_STEPS, substeps=2)
ELASTIC = PointMassEnv(PARAMS)
FIXED = PointMassEnv(PARAMS, fixed_duration=0.2)

GOAL, CRASH, TIMEOUT, MOVE = range(4)
# Per row: position, velocity, goal, obstacle, control steps already taken.
SCENES = {
    GOAL: ((0.3, -0.2), (0.0, 0.0), (0.3, -0.2), (-0.6, 0.6), 5),  # at rest on the goal
    CRASH: ((-0.3, 0.0), (2.0, 0.0), (0.8, 0.8), (0.0, 0.0), 2),  # 0.25 m from the obstacle at 2 m/s
    TIMEOUT: ((0.5, 0.5), (0.0, 0.0), (-0.7, -0.7), (0.7, -0.7), MAX_STEPS - 1),  # idle, last step
    MOVE: ((-0.4, -0.4), (0.0, 0.0), (0.6, 0.2), (0.5, -0.6), 3),  # pushed, far from everything
}


def elastic_action(duration, fx, fy):
    p = PARAMS
    a0 = 2.0 * (duration - p.min_duration) / (p.max_duration - p.min_duration) - 1.0
    return [a0, fx, fy]


ACTIONS = {
    # Rows GOAL, CRASH, TIMEOUT, MOVE. The crash action pushes on into the obstacle.
    "elastic": [elastic_action(0.3, 0.0, 0.0), elastic_action(1.0, 1.0, 0.0), elastic_action(0.1, 0.0, 0.0), elastic_action(0.2, 0.6, 0.4)],
    "fixed": [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.6, 0.4]],
}
ENVS = {"elastic": ELASTIC, "fixed": FIXED}


def hand_built_states(env: PointMassEnv):
    """Four env states (one per scene), each with its obs recomputed from its physics."""
    base = jax.vmap(env.reset)(jax.random.split(jax.random.key(7), len(SCENES)))
    rows = [SCENES[i] for i in range(len(SCENES))]
    f32 = lambda k: jnp.asarray([r[k] for r in rows], jnp.float32)  # noqa: E731
    ps = base.pipeline_state.replace(
        pos=f32(0), vel=f32(1), goal=f32(2), obstacle=f32(3),
        control_steps=jnp.asarray([r[4] for r in rows], jnp.int32),
    )
    obs = jax.vmap(lambda s: observe(env.params, s))(ps)
    return base.replace(pipeline_state=ps, obs=obs)


def expected_step(mode):
    """What one step of each scene does, worked out by hand from the physics (env.step's
    own correctness is tests/test_env*.py's): final obs, reward and elapsed time per row."""
    p = PARAMS
    friction_accel = p.friction_coefficient * p.gravity
    acts = np.asarray(ACTIONS[mode], np.float64)
    if mode == "fixed":
        durations, forces = np.full(4, 0.2), acts * p.force_limit
    else:
        durations = p.min_duration + 0.5 * (acts[:, 0] + 1.0) * (p.max_duration - p.min_duration)
        forces = acts[:, 1:] * p.force_limit
    pos = np.array([SCENES[i][0] for i in range(4)], np.float64)
    vel = np.array([SCENES[i][1] for i in range(4)], np.float64)
    goal = np.array([SCENES[i][2] for i in range(4)], np.float64)
    obstacle = np.array([SCENES[i][3] for i in range(4)], np.float64)
    elapsed = durations.copy()
    # GOAL and TIMEOUT rest with no force: they stay put. MOVE starts from rest under a
    # constant force above friction: straight-line constant acceleration (well below the
    # speed limit). CRASH runs at the speed limit (2 m/s) into the obstacle.
    f = forces[MOVE]
    accel = np.linalg.norm(f) / p.mass - friction_accel
    direction = f / np.linalg.norm(f)
    t = durations[MOVE]
    pos[MOVE] = pos[MOVE] + 0.5 * accel * t**2 * direction
    vel[MOVE] = accel * t * direction
    assert np.linalg.norm(vel[MOVE]) < p.max_speed
    gap = np.linalg.norm(obstacle[CRASH] - pos[CRASH]) - p.obstacle_radius
    elapsed[CRASH] = gap / p.max_speed
    pos[CRASH] = pos[CRASH] + np.array([gap, 0.0])
    obs = np.concatenate([pos, obstacle, goal, vel / p.max_speed, durations[:, None] / p.max_duration, forces / p.force_limit], axis=1)
    distance = np.linalg.norm(pos - goal, axis=1)
    task = np.array([p.goal_reward, p.crash_reward, -distance[TIMEOUT], -distance[MOVE]])
    reward = task - p.energy_per_step - elapsed
    return obs, reward, elapsed


def np_(x):
    return np.asarray(x)


@pytest.mark.parametrize("mode", ["elastic", "fixed"])
def test_env_step_batch_transitions_at_goal_crash_time_limit(mode):
    env = ENVS[mode]
    states = hand_built_states(env)
    actions = jnp.asarray(ACTIONS[mode], jnp.float32)
    nxt, tr = jax.jit(lambda s, a: env_step_batch(env, env.params, s, a))(states, actions)
    final_obs, reward, elapsed = expected_step(mode)

    # The scene is what it claims to be: the step's metrics describe the finished step.
    np.testing.assert_array_equal(np_(nxt.metrics["reached_goal"]), [1, 0, 0, 0])
    np.testing.assert_array_equal(np_(nxt.metrics["crashed"]), [0, 1, 0, 0])
    np.testing.assert_array_equal(np_(nxt.done), [1, 1, 1, 0])

    # Termination only at goal and crash; truncation only at the time limit.
    np.testing.assert_array_equal(np_(tr.terminated), [1, 1, 0, 0])
    np.testing.assert_array_equal(np_(tr.truncated), [0, 0, 1, 0])

    # obs/action are what was acted on; reward and elapsed are the step's own.
    np.testing.assert_array_equal(np_(tr.obs), np_(states.obs))
    np.testing.assert_array_equal(np_(tr.action), np_(actions))
    np.testing.assert_allclose(np_(tr.elapsed), elapsed, atol=1e-4)
    np.testing.assert_allclose(np_(tr.reward), reward, atol=1e-3)

    # next_obs is the finished episode's final observation (env.step's, before the
    # auto-reset), in every row.
    np.testing.assert_allclose(np_(tr.next_obs), final_obs, atol=1e-4)

    # The returned state: fresh tasks where an episode ended, the moved body elsewhere.
    # The fresh task is drawn from the key the finished task carried (step keeps it).
    fresh = jax.vmap(env.reset)(states.pipeline_state.key)
    for i in (GOAL, CRASH, TIMEOUT):
        np.testing.assert_array_equal(np_(nxt.obs[i]), np_(fresh.obs[i]))
        np.testing.assert_array_equal(np_(nxt.pipeline_state.pos[i]), np_(fresh.pipeline_state.pos[i]))
        np.testing.assert_array_equal(np_(nxt.pipeline_state.goal[i]), np_(fresh.pipeline_state.goal[i]))
        assert int(nxt.pipeline_state.control_steps[i]) == 0
        assert float(nxt.pipeline_state.task_time[i]) == 0.0
        # ...and that fresh obs is not what the transition stored as next_obs.
        assert np.abs(np_(nxt.obs[i]) - np_(tr.next_obs[i])).max() > 1e-2
    np.testing.assert_allclose(np_(nxt.obs[MOVE]), final_obs[MOVE], atol=1e-4)
    assert int(nxt.pipeline_state.control_steps[MOVE]) == SCENES[MOVE][4] + 1
    # The state's obs is the observation of its own physics.
    np.testing.assert_allclose(np_(nxt.obs), np_(jax.vmap(lambda s: observe(env.params, s))(nxt.pipeline_state)), atol=1e-6)

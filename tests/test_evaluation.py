"""Evaluation counting: run_episodes on real episodes whose outcomes are forced, and
summarize on hand-built metrics, against values worked out by hand."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from seac_jax.env import EnvParams, PointMassEnv
from seac_jax.rollout import EvalMetrics, reset_batch, run_episodes, summarize

MAX_STEPS = 10
IDLE_DURATION = 0.01
# A 1 x 1 m world and a high speed limit: from rest, a full push covers any distance in
# the world within one step (0.5 * 3.23 m/s^2 * 1 s^2 = 1.6 m > sqrt(2) m), under the limit.
PARAMS = EnvParams(world_half_size=0.5, max_speed=4.0, max_steps=MAX_STEPS, substeps=2)
ENV = PointMassEnv(PARAMS)
EPISODES = 9
SEEK_GOAL, SEEK_OBSTACLE, IDLE = range(3)  # role of row i is i % 3
ACCEL = PARAMS.force_limit / PARAMS.mass - PARAMS.friction_coefficient * PARAMS.gravity


def duration_action(duration):
    p = PARAMS
    return 2.0 * (duration - p.min_duration) / (p.max_duration - p.min_duration) - 1.0


def act(obs: jax.Array) -> jax.Array:
    """Row 3k: one full-force step of exactly the length that ends on the goal (from
    rest: d = a t^2 / 2). Row 3k+1: a full 1 s push straight at the obstacle. Row 3k+2:
    the shortest step with no force, every step (the episode runs out of time)."""
    half = PARAMS.world_half_size
    pos, obstacle, goal = obs[:, 0:2] * half, obs[:, 2:4] * half, obs[:, 4:6] * half
    role = jnp.arange(obs.shape[0]) % 3

    def push(target):
        delta = target - pos
        dist = jnp.sqrt(jnp.sum(delta**2, axis=1, keepdims=True))
        return delta / dist, dist[:, 0]

    to_goal, goal_dist = push(goal)
    to_obstacle, _ = push(obstacle)
    t_goal = jnp.sqrt(2.0 * goal_dist / ACCEL)
    seek_goal = jnp.concatenate([duration_action(t_goal)[:, None], to_goal], axis=1)
    seek_obstacle = jnp.concatenate([jnp.ones((obs.shape[0], 1)), to_obstacle], axis=1)
    idle = jnp.concatenate([jnp.full((obs.shape[0], 1), duration_action(IDLE_DURATION)), jnp.zeros((obs.shape[0], 2))], axis=1)
    role = role[:, None]
    return jnp.where(role == SEEK_GOAL, seek_goal, jnp.where(role == SEEK_OBSTACLE, seek_obstacle, idle)).astype(jnp.float32)


def first_touch(start, target, centre, radius):
    """Distance along the segment start -> target where it first enters the disc, or None."""
    d = target - start
    length = np.linalg.norm(d)
    u = d / length
    e = start - centre
    b = e @ u
    c = e @ e - radius**2
    disc = b * b - c
    if disc < 0:
        return None
    s = -b - np.sqrt(disc)
    return s if 0.0 <= s <= length else None


def expected_outcomes(key):
    """Per episode (reached, crashed, timed out, return, steps, task time), by hand."""
    states = reset_batch(ENV, key, EPISODES)
    ps = states.pipeline_state
    p = PARAMS
    rows = []
    for i in range(EPISODES):
        start, goal, obstacle = (np.asarray(x[i], np.float64) for x in (ps.pos, ps.goal, ps.obstacle))
        if i % 3 == IDLE:
            dist = np.linalg.norm(goal - start)
            step_reward = -dist - p.energy_per_step - IDLE_DURATION
            rows.append((0, 0, 1, MAX_STEPS * step_reward, MAX_STEPS, MAX_STEPS * IDLE_DURATION))
            continue
        target = goal if i % 3 == SEEK_GOAL else obstacle
        hit = first_touch(start, target, obstacle, p.obstacle_radius)
        if hit is not None:
            t = np.sqrt(2.0 * hit / ACCEL)
            rows.append((0, 1, 0, p.crash_reward - p.energy_per_step - t, 1, t))
        else:
            t = np.sqrt(2.0 * np.linalg.norm(goal - start) / ACCEL)
            rows.append((1, 0, 0, p.goal_reward - p.energy_per_step - t, 1, t))
        # A goal path that clears the obstacle by a hair would make the outcome a coin toss:
        # it must pass well clear or hit well inside.
        u = (target - start) / np.linalg.norm(target - start)
        e = obstacle - start
        miss = np.linalg.norm(e - (e @ u) * u)
        assert abs(miss - p.obstacle_radius) > 5e-3 or i % 3 == SEEK_OBSTACLE
    return np.asarray(rows, np.float64)


def test_run_episodes_counts_forced_goal_crash_and_timeout():
    key = jax.random.key(11)
    metrics = jax.jit(lambda k: run_episodes(ENV, act, k, EPISODES))(key)
    m = jax.tree.map(np.asarray, metrics)
    exp = expected_outcomes(key)
    reached, crashed, timed_out, returns, steps, task_time = exp.T
    # The case holds every outcome, the goal-seekers mostly succeed.
    assert reached.sum() >= 2 and crashed.sum() >= 3 and timed_out.sum() == 3
    np.testing.assert_array_equal(m.reached_goal, reached)
    np.testing.assert_array_equal(m.crashed, crashed)
    np.testing.assert_array_equal(m.timed_out, timed_out)
    np.testing.assert_array_equal(m.control_steps, steps)
    np.testing.assert_allclose(m.energy, steps * PARAMS.energy_per_step)
    # The env times a crash by interpolating linearly in time along a chord of the
    # accelerating path, which puts it up to ~6 ms early here: 10 ms of slack on crashes.
    slack = np.where(crashed > 0, 1e-2, 1e-4)
    assert np.all(np.abs(m.task_time - task_time) <= slack), (m.task_time, task_time)
    assert np.all(np.abs(m.episode_return - returns) <= slack + 1e-4), (m.episode_return, returns)

    s = summarize(metrics)
    assert s["episodes"] == EPISODES
    assert s["success_rate"] == pytest.approx(reached.sum() / EPISODES)
    assert s["crash_rate"] == pytest.approx(crashed.sum() / EPISODES)
    assert s["timeout_rate"] == pytest.approx(3 / EPISODES)
    # Six one-step episodes and three of MAX_STEPS steps.
    assert s["mean_control_steps"] == pytest.approx((6 + 3 * MAX_STEPS) / EPISODES)
    assert s["median_control_steps"] == 1.0
    # p90 of 9 sorted values: position 0.9 * 8 = 7.2, between two MAX_STEPS values.
    assert s["p90_control_steps"] == float(MAX_STEPS)
    assert s["mean_return"] == pytest.approx(returns.mean(), abs=1e-2)
    assert s["energy_per_task"] == pytest.approx((6 + 3 * MAX_STEPS) / EPISODES * PARAMS.energy_per_step)
    assert s["mean_task_time"] == pytest.approx(task_time.mean(), abs=1e-2)


def test_summarize_on_hand_built_metrics():
    f = lambda *v: jnp.asarray(v, jnp.float32)  # noqa: E731
    metrics = EvalMetrics(
        reached_goal=f(1, 0, 0, 1, 0),
        crashed=f(0, 1, 0, 0, 0),
        timed_out=f(0, 0, 1, 0, 1),
        episode_return=f(90.0, -110.0, -40.0, 95.0, -35.0),
        control_steps=f(3, 1, 10, 4, 7),
        task_time=f(1.0, 0.5, 2.0, 1.5, 3.0),
        energy=f(3, 1, 10, 4, 7),
    )
    s = summarize(metrics)
    assert s["episodes"] == 5
    assert s["success_rate"] == pytest.approx(0.4)
    assert s["crash_rate"] == pytest.approx(0.2)
    assert s["timeout_rate"] == pytest.approx(0.4)
    assert s["mean_return"] == pytest.approx(0.0)
    # Sorted steps 1 3 4 7 10: mean 5, median 4, p90 at position 3.6: 7 + 0.6 * 3 = 8.8.
    assert s["mean_control_steps"] == pytest.approx(5.0)
    assert s["median_control_steps"] == pytest.approx(4.0)
    assert s["p90_control_steps"] == pytest.approx(8.8)
    assert s["mean_task_time"] == pytest.approx(1.6)
    assert s["energy_per_task"] == pytest.approx(5.0)
    assert all(isinstance(v, float) for k, v in s.items() if k != "episodes")

"""Evaluate an exported policy (or a run dir holding one) on fresh tasks.

    python -m seac_jax.evaluate RUN_DIR_OR_POLICY --episodes 1000 --seed S [--json PATH] [--trace K]

Runs deterministic episodes and prints success, crash and time-out rates, mean return,
mean/median/p90 control steps per task, mean task time, energy per task, decision FLOPs
and parameter bytes, the crash rates of the near-path tasks (whose obstacle lies on or
near the straight way to the goal, where nearly all crashes happen) and of the others, and
how many crashes each control step had.
``--trace K`` also writes K episode traces (positions, durations and forces per step) as
JSON beside the results, for plots.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from typing import NamedTuple

import jax
import numpy as np

from seac_jax.env import EnvParams, PointMassEnv
from seac_jax.policy import LoadedPolicy, load
from seac_jax.rollout import EvalMetrics, play_episodes, reset_batch, summarize


def policy_path(target: str) -> str:
    """The policy file named, or the policy.npz inside a run dir."""
    path = os.path.join(target, "policy.npz") if os.path.isdir(target) else target
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no policy at {path!r}: give a policy .npz or a run dir that holds policy.npz")
    return path


def env_for(policy: LoadedPolicy) -> PointMassEnv:
    """The env the policy was exported for (its constants and control mode)."""
    fields = dict(policy.meta["env_params"])
    return PointMassEnv(EnvParams(**fields), fixed_duration=policy.meta["fixed_duration"])


class Tasks(NamedTuple):
    """Where each task of an evaluation starts, its goal and its obstacle, m (NumPy, (episodes, 2))."""

    start: np.ndarray
    goal: np.ndarray
    obstacle: np.ndarray

    @classmethod
    def of(cls, pipeline_state) -> Tasks:
        """The tasks of a batch of reset pipeline states (arrays as they come)."""
        return cls(pipeline_state.pos, pipeline_state.goal, pipeline_state.obstacle)


def outcomes(policy: LoadedPolicy, episodes: int, seed: int) -> tuple[EvalMetrics, Tasks]:
    """Per-task outcomes (NumPy arrays) of deterministic episodes on fresh tasks drawn from
    ``seed``, and those tasks."""
    env = env_for(policy)

    def play(key):
        states = reset_batch(env, key, episodes)
        return play_episodes(env, policy.jax_act, states), Tasks.of(states.pipeline_state)

    return jax.tree.map(np.asarray, jax.jit(play)(jax.random.key(seed)))


# A task is near-path when its obstacle's edge is within this of the straight segment from
# start to goal, m: a detour is then needed, or close to it.
NEAR_PATH_CLEARANCE = 0.08


def path_clearance(start: np.ndarray, goal: np.ndarray, obstacle: np.ndarray, obstacle_radius: float) -> np.ndarray:
    """Distance from the obstacle's edge to the straight start-goal segment, m (negative: the segment crosses it)."""
    way = goal - start
    along = np.sum((obstacle - start) * way, axis=-1) / np.maximum(np.sum(way * way, axis=-1), 1e-12)
    nearest = start + np.clip(along, 0.0, 1.0)[..., None] * way
    return np.linalg.norm(nearest - obstacle, axis=-1) - obstacle_radius


def near_path_rates(metrics: EvalMetrics, clearance: np.ndarray) -> dict:
    """The share of near-path tasks and the crash rates of those and of the others (None where there are none)."""
    near = clearance < NEAR_PATH_CLEARANCE
    crashed = np.asarray(metrics.crashed) > 0.5

    def rate(mask):
        return float(crashed[mask].mean()) if mask.any() else None

    return {"near_path_tasks": float(near.mean()), "near_path_crash_rate": rate(near), "other_crash_rate": rate(~near)}


def crashes_by_step(metrics: EvalMetrics) -> list[int]:
    """How many tasks crashed in each control step: entry k counts the crashes in step k + 1."""
    crashed = np.asarray(metrics.crashed) > 0.5
    steps = np.asarray(metrics.control_steps)[crashed].astype(np.int64)
    return np.bincount(steps - 1).tolist()


def evaluate_policy(policy: LoadedPolicy, episodes: int, seed: int) -> dict:
    """Deterministic episodes on fresh tasks drawn from ``seed``; returns the summary."""
    metrics, tasks = outcomes(policy, episodes, seed)
    out = summarize(metrics)
    clearance = path_clearance(tasks.start, tasks.goal, tasks.obstacle, env_for(policy).params.obstacle_radius)
    out.update(near_path_rates(metrics, clearance))
    out.update(crashes_by_step=crashes_by_step(metrics))
    out.update(decision_flops=policy.decision_flops, param_bytes=policy.param_bytes, seed=seed)
    return out


def traces(policy: LoadedPolicy, count: int, seed: int) -> list[dict]:
    """Per-step positions (at each step's end), durations and forces of ``count`` episodes
    (tasks from ``seed``), with the world's and the discs' sizes (what ``seac_jax.plot.episode`` draws)."""
    env = env_for(policy)
    states = reset_batch(env, jax.random.key(seed), count)
    max_steps = env.params.max_steps

    def body(s, _):
        nxt = jax.vmap(env.step)(s, policy.jax_act(s.obs))
        ps = nxt.pipeline_state
        return nxt, (ps.pos, ps.last_duration, ps.last_force, nxt.done, s.done)

    _, (pos, dur, force, done, was_done) = jax.jit(lambda s: jax.lax.scan(body, s, None, max_steps))(states)
    start, goal, obstacle = jax.tree.map(np.asarray, Tasks.of(states.pipeline_state))
    pos, dur, force, done, was_done = map(np.asarray, (pos, dur, force, done, was_done))
    p = env.params
    sizes = dict(world_half_size=p.world_half_size, goal_radius=p.goal_radius, obstacle_radius=p.obstacle_radius,
                 max_duration=p.max_duration)
    out = []
    for i in range(count):
        live = was_done[:, i] < 0.5  # steps taken before the episode had ended
        out.append(
            dict(
                **{k: float(v) for k, v in sizes.items()},
                start=start[i].tolist(),
                goal=goal[i].tolist(),
                obstacle=obstacle[i].tolist(),
                positions=pos[live, i].tolist(),
                durations=dur[live, i].tolist(),
                forces=force[live, i].tolist(),
            )
        )
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m seac_jax.evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("target", help="a policy .npz or a run dir holding policy.npz")
    parser.add_argument("--episodes", type=int, default=1000, help="fresh tasks to run (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the tasks")
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    parser.add_argument("--trace", type=int, default=0, help="write this many episode traces (JSON) for plots")
    args = parser.parse_args(argv)
    if args.episodes <= 0:
        parser.error(f"--episodes={args.episodes} must be a positive integer")
    if args.trace < 0:
        parser.error(f"--trace={args.trace} must be >= 0")
    try:
        policy = load(policy_path(args.target))
    except (FileNotFoundError, ValueError, OSError) as err:
        parser.error(str(err))
    result = evaluate_policy(policy, args.episodes, args.seed)
    for key, value in result.items():
        print(f"{key:>22}: {value:.4g}" if isinstance(value, float) else f"{key:>22}: {value}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
    if args.trace:
        path = (os.path.splitext(args.json)[0] if args.json else "evaluation") + "_traces.json"
        with open(path, "w") as f:
            json.dump(traces(policy, args.trace, args.seed), f)
        print(f"wrote {args.trace} traces to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

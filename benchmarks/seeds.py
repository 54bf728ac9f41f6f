"""Train one algorithm for several seeds vmapped in one program, with learning curves.

The seeds share every compiled program: ``init``, ``warmup``, the training chunk and the
evaluation are each ``jit(vmap(...))`` over a leading seed axis. Seed ``s`` of a vmapped run
is the same computation as ``python -m seac_jax.train --seed s`` (its train key and its
evaluation keys are split from ``jax.random.key(s)`` the same way).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import numpy as np

from seac_jax.rollout import EvalMetrics, summarize
from seac_jax.train import Config, iteration_plan, make_algorithm


@dataclasses.dataclass
class SeedRuns:
    """What a multi-seed run leaves: the stacked final states and per-evaluation curves."""

    config: Config
    seeds: list[int]
    states: Any
    """Train states with a leading seed axis."""
    curve: list[dict]
    """One entry per evaluation: env_steps, wall_time and per-seed lists of each summary."""
    wall_s: float
    """Seconds from start to the last chunk, compilation included."""
    stopped_by_budget: bool

    def state(self, i: int):
        """The train state of the i-th seed."""
        return jax.tree.map(lambda x: x[i], self.states)


def train_seeds(
    config: Config,
    seeds: Sequence[int],
    budget_s: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> SeedRuns:
    """Train ``config`` for every seed at once; stop at an evaluation once ``budget_s`` is spent."""
    config.validate()
    start = time.perf_counter()
    algo = make_algorithm(config)
    hp = config.hyperparams()
    chunk_iters, total_iters = iteration_plan(config)

    keys = jax.vmap(jax.random.split)(jax.vmap(jax.random.key)(np.asarray(seeds, np.uint32)))
    train_keys, eval_keys = keys[:, 0], keys[:, 1]
    init = jax.jit(jax.vmap(algo.init, in_axes=(0, None)))
    warmup = jax.jit(jax.vmap(algo.warmup), donate_argnums=0)
    chunk = jax.jit(jax.vmap(lambda s, h: algo.train_iterations(s, h, chunk_iters), in_axes=(0, None)), donate_argnums=0)
    evaluate = jax.jit(jax.vmap(algo.evaluate))
    split = jax.jit(jax.vmap(jax.random.split))

    states = warmup(init(train_keys, hp))
    curve: list[dict] = []
    done_iters = 0
    stopped = False
    while done_iters < total_iters:
        states, _ = chunk(states, hp)
        jax.block_until_ready(states)
        done_iters += chunk_iters
        both = split(eval_keys)
        eval_keys, k = both[:, 0], both[:, 1]
        metrics = jax.tree.map(np.asarray, evaluate(states, k))
        per_seed = [summarize(jax.tree.map(lambda x, i=i: x[i], metrics)) for i in range(len(seeds))]
        point = {
            "env_steps": int(np.asarray(states.env_steps)[0]),
            "wall_time": time.perf_counter() - start,
            **{name: [s[name] for s in per_seed] for name in per_seed[0]},
        }
        curve.append(point)
        if progress is not None:
            progress(
                f"{config.algo}: {point['env_steps']:>10,} steps  {point['wall_time']:6.0f} s  "
                f"success {np.mean(point['success_rate']):.3f}  steps/task {np.mean(point['mean_control_steps']):.2f}"
            )
        if budget_s is not None and time.perf_counter() - start > budget_s and done_iters < total_iters:
            stopped = True
            break
    return SeedRuns(config, list(seeds), states, curve, time.perf_counter() - start, stopped)


def evaluate_seeds(runs: SeedRuns, key: jax.Array, episodes: int) -> EvalMetrics:
    """Per-task outcomes of every seed's policy on the same ``episodes`` tasks from ``key``."""
    algo = make_algorithm(dataclasses.replace(runs.config, eval_episodes=episodes))
    run = jax.jit(jax.vmap(algo.evaluate, in_axes=(0, None)))
    return jax.tree.map(np.asarray, run(runs.states, key))


def time_to(curve: Sequence[dict], success: float) -> float | None:
    """Wall seconds until the seeds' mean evaluation success first reached ``success``."""
    for point in curve:
        if np.mean(point["success_rate"]) >= success:
            return point["wall_time"]
    return None

"""Train one algorithm for several seeds vmapped in one program, with learning curves.

A thin layer over ``seac_jax.loop.train(config, seeds=...)``: the seeds share every
compiled program, and seed ``s`` of a vmapped run is the same computation as
``python -m seac_jax.train --seed s``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from seac_jax.compilation_cache import CacheUse, cache_use
from seac_jax.configs import Config
from seac_jax.loop import train
from seac_jax.members import Members
from seac_jax.plan import step_plan
from seac_jax.programs import programs_for
from seac_jax.rollout import EvalMetrics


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
    compilation: CacheUse
    """The programs the run loaded from the persistent compilation cache and compiled."""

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
    start, before = time.perf_counter(), cache_use()

    def say(line: dict) -> None:
        if progress is not None:
            ev = line["eval"]
            progress(
                f"{config.algo}: {line['env_steps']:>10,} steps  {line['wall_time']:6.0f} s  "
                f"success {np.mean(ev['success_rate']):.3f}  steps/task {np.mean(ev['mean_control_steps']):.2f}"
            )

    states, history = train(config, seeds=list(seeds), budget_s=budget_s, log=say, checkpoint_every=None)
    curve = [{"env_steps": line["env_steps"], "wall_time": line["wall_time"], **line["eval"]} for line in history]
    wall_s = time.perf_counter() - start
    return SeedRuns(config, list(seeds), states, curve, wall_s, step_plan(config).ended_early(history),
                    cache_use().since(before))


def evaluate_seeds(runs: SeedRuns, key: jax.Array, episodes: int) -> EvalMetrics:
    """Per-task outcomes of every seed's policy on the same ``episodes`` tasks from ``key``.

    Runs the training's own evaluation program (compiled once per process), so as many
    episodes as the training evaluates compile nothing new.
    """
    config = dataclasses.replace(runs.config, eval_episodes=episodes)
    members = Members.of(config, runs.seeds)
    evaluate = programs_for(config, members).evaluate
    keys = jnp.broadcast_to(key, (len(runs.seeds), *key.shape))
    return jax.tree.map(np.asarray, evaluate(runs.states, keys, members.hyperparams(config)[0]))

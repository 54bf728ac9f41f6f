"""What the claims train: each (condition, variant) pair is one vmapped run of several seeds
(and, for the trade-off curve, a sweep of SEAC's reward weights), evaluated on 1000 fresh
tasks per seed, with the learned durations read off 100 example tasks per seed."""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import jax
import numpy as np
from scipy import stats

from benchmarks.results_io import code_version
from seac_jax.configs import Config, preset
from seac_jax.env_params import EnvParams
from seac_jax.evaluate import traces
from seac_jax.experiment import run, write_policies
from seac_jax.plan import step_plan
from seac_jax.rollout import EvalMetrics
from seac_jax.policy import load
from seac_jax.run_dir import POLICIES_DIR

EVAL_TASKS = 1000
"""Fresh tasks each seed is evaluated on (a smoke run passes fewer)."""
DURATION_TASKS = 100
"""Example tasks per seed whose step durations claim 4 reads."""
DURATION_TASKS_SEED = 2024
"""Their task seed (the report's 100 tasks)."""
STEPS_BY_INDEX = 4
"""Mean duration of the first this many steps of an episode."""


class Condition(NamedTuple):
    """A setting the claims are tested under: a preset and changes to the env."""

    preset: str
    env: Mapping[str, object]
    about: str
    """One line for the tables."""
    fields: Mapping[str, object] = {}
    """Config fields it changes besides the preset's."""
    budget_minutes: float | None = None
    """A tighter wall-clock cap for its runs than ``--budget-minutes`` (None: that one)."""


CONDITIONS: dict[str, Condition] = {
    "default": Condition("default", {}, "our default physics (friction 0.18) and presets"),
    "friction-0.6": Condition("default", {"friction_coefficient": 0.6}, "the paper's table's friction (its code runs 0.18)"),
    "goal-on-path": Condition("default", {"goal_on_path": True}, "the goal counts when touched anywhere on a step's path"),
    "randomised-physics": Condition(
        "default", {"mass_range": (10.0, 30.0), "friction_range": (0.09, 0.27), "force_limit_range": (75.0, 125.0)},
        "each episode's mass 10-30 kg, friction 0.09-0.27, force limit 75-125 N (not observed)"),
    "mass-change": Condition(
        "default", {"mass_change_range": (10.0, 40.0)},
        "the mass jumps once, within the first second, to 10-40 kg (not observed)"),
    # One SAC update of the paper's (256, 256) networks costs ~0.57 GFLOP, so its 3 M updates
    # take hours a seed on a CPU: it gets the wall time our default SEAC run takes, and is
    # evaluated often enough for that cap to stop it.
    "paper-preset": Condition("paper", {}, "the paper's Appendix B: (256, 256) networks, update-to-data 1; "
                              "20 min a run", {"eval_every": 16_384}, budget_minutes=20.0),
}

VARIANTS: dict[str, tuple[str, dict]] = {
    "seac": ("seac", {}),
    "seac+moseac": ("seac", {"adaptive_reward": True}),
    "sac": ("sac", {}),
    "ppo": ("ppo", {}),
}
"""Variant label -> (algorithm, config fields it changes)."""


def config_for(condition: str, variant: str, **overrides) -> Config:
    """The config a (condition, variant) run trains (``overrides``: e.g. a smoke run's sizes)."""
    cond = CONDITIONS[condition]
    algo, fields = VARIANTS[variant]
    env = dataclasses.replace(overrides.pop("env", EnvParams()), **cond.env)
    return preset(cond.preset, algo, env=env, **(dict(cond.fields) | fields | overrides))


def run_name(condition: str, variant: str) -> str:
    """The key of a run in claims.json and the folder name of its policies."""
    return f"{condition}/{variant}"


def run_label(condition: str, variant: str, sweep: Mapping | None = None) -> str:
    """The key of a run in claims.json, the reward-weight sweep's ending in `` sweep``."""
    return run_name(condition, variant) + (" sweep" if sweep else "")


def setting_rows(result: dict) -> dict[str, list[dict]]:
    """A run's rows grouped by sweep setting, keyed like ``alpha_time=2`` (one group, keyed
    "", without a sweep)."""
    groups: dict[str, list[dict]] = {}
    for row in result["rows"]:
        groups.setdefault(", ".join(f"{k}={row[k]:g}" for k in result["sweep"]), []).append(row)
    return groups


def solved_stats(outcomes: EvalMetrics) -> dict:
    """Control steps and task time per solved task (means over the tasks whose goal was
    reached; NaN if none was): what the paper's steps and times per task measure, without
    the few time-outs (500 steps each) that would dominate a mean over every task."""
    reached = np.asarray(outcomes.reached_goal) > 0.5
    if not reached.any():
        return {"solved_control_steps": math.nan, "solved_task_time": math.nan}
    return {"solved_control_steps": float(np.asarray(outcomes.control_steps)[reached].mean()),
            "solved_task_time": float(np.asarray(outcomes.task_time)[reached].mean())}


def duration_stats(episodes: Sequence[dict]) -> dict:
    """How one policy's durations change as the goal nears, over its example episodes.

    ``first_minus_last``: mean over episodes of two or more steps of the first step's
    duration less the last's (> 0: long first, short last). ``distance_correlation``:
    Spearman's correlation of each step's duration with its distance to the goal at the
    step's start, over all steps (> 0: longer steps farther away). ``by_step``: the mean
    duration of the k-th step over the episodes that have one.
    """
    multi = [e for e in episodes if len(e["durations"]) >= 2]
    durations, distances = [], []
    for e in episodes:
        starts = np.asarray([e["start"], *e["positions"][:-1]])
        distances.extend(np.linalg.norm(starts - np.asarray(e["goal"]), axis=-1).tolist())
        durations.extend(e["durations"])
    by_step = []
    for k in range(STEPS_BY_INDEX):
        taken = [e["durations"][k] for e in episodes if len(e["durations"]) > k]
        by_step.append(float(np.mean(taken)) if taken else None)
    corr = float(stats.spearmanr(distances, durations).statistic) if len(set(durations)) > 1 else 0.0
    return {
        "first_minus_last": float(np.mean([e["durations"][0] - e["durations"][-1] for e in multi])) if multi else 0.0,
        "multi_step_share": len(multi) / max(len(episodes), 1),
        "distance_correlation": corr if np.isfinite(corr) else 0.0,
        "by_step": by_step,
    }


def train_and_measure(condition: str, variant: str, seeds: Sequence[int], budget_s: float, out_dir: str,
                      say: Callable[[str], None], sweep: Mapping[str, Sequence[float]] | None = None,
                      episodes: int = EVAL_TASKS, **overrides) -> dict:
    """Train one (condition, variant) for every seed (x setting) at once; its table and durations."""
    config = config_for(condition, variant, **overrides)
    code = code_version()  # the code that trains it (files may change while it does)
    start = time.perf_counter()

    label = run_label(condition, variant, sweep)

    def progress(line: dict) -> None:
        ev = line["eval"]
        say(f"{label}: {line['env_steps']:>10,} steps {line['wall_time']:6.0f} s  "
            f"success {np.mean(ev['success_rate']):.3f}  steps/task {np.mean(ev['mean_control_steps']):.2f}")

    ex = run(config, seeds=list(seeds), sweep=dict(sweep) if sweep else None, budget_s=budget_s,
             episodes=episodes, log=progress, checkpoint_every=None)
    result = {
        "condition": condition,
        "variant": variant,
        "config": config.to_json(),
        "seeds": list(seeds),
        "sweep": {k: list(v) for k, v in (sweep or {}).items()},
        "rows": ex.table,
        "wall_s": time.perf_counter() - start,
        "stopped_by_budget": step_plan(config).ended_early(ex.history),
        "budget_s": budget_s,
        "code": code,
        "date": time.strftime("%Y-%m-%d"),
    }
    folder = os.path.join(out_dir, POLICIES_DIR, label.replace("/", "_").replace(" ", "_"))
    write_policies(folder, config, ex.members, ex.states)  # every run's, to measure more without training
    for i, (row, name) in enumerate(zip(result["rows"], ex.members.names(), strict=True)):
        row.update(solved_stats(jax.tree.map(lambda x, i=i: x[i], ex.outcomes)))
        if config.elastic:
            policy = load(os.path.join(folder, POLICIES_DIR, f"{name}.npz"))
            row["durations"] = duration_stats(traces(policy, min(DURATION_TASKS, episodes), DURATION_TASKS_SEED))
    return result

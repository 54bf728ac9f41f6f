"""The step plan: how a config's ``total_steps`` becomes warm-up, training iterations,
evaluation chunks and the default learning-rate horizon, computed once for every entry point."""

from __future__ import annotations

from typing import NamedTuple

from seac_jax.configs import Config


class StepPlan(NamedTuple):
    """Counts of one run, all derived from its config by :func:`step_plan`."""

    steps_per_iteration: int
    """Transitions one training iteration collects (num_envs for SAC, a rollout for PPO)."""
    updates_per_iteration: int
    """Gradient updates one training iteration applies."""
    warmup_iterations: int
    """Vectorised env steps of uniform random actions before training."""
    warmup_steps: int
    """Transitions the warm-up collects."""
    iterations: int
    """Training iterations after the warm-up."""
    chunk_iterations: int
    """Iterations between two evaluations (the last chunk may be shorter)."""

    @property
    def total_updates(self) -> int:
        """Gradient updates of the whole run: the default learning-rate horizon (``lr_horizon=None``)."""
        return self.iterations * self.updates_per_iteration

    @property
    def env_steps(self) -> int:
        """Transitions the whole run collects, warm-up included."""
        return self.warmup_steps + self.iterations * self.steps_per_iteration

    @property
    def chunks(self) -> int:
        """Evaluations of the run (one after every chunk)."""
        return -(-self.iterations // self.chunk_iterations)

    def ended_early(self, history: list[dict]) -> bool:
        """Whether a run whose log is ``history`` stopped before its last step (a time budget, or a success level reached)."""
        return bool(history) and history[-1]["env_steps"] < self.env_steps

    def chunk_after(self, done_iterations: int) -> int:
        """Iterations of the chunk that starts after ``done_iterations``."""
        return min(self.chunk_iterations, self.iterations - done_iterations)


def step_plan(config: Config) -> StepPlan:
    """The plan of a run: it collects ``total_steps`` transitions, rounded up to a whole
    iteration (so within one iteration of what was asked), warm-up included."""
    per_iteration = config.steps_per_iteration
    warmup_iterations = config.warmup_iterations
    warmup_steps = warmup_iterations * config.num_envs
    iterations = max(0, -(-(config.total_steps - warmup_steps) // per_iteration))
    return StepPlan(
        steps_per_iteration=per_iteration,
        updates_per_iteration=config.updates_per_iteration,
        warmup_iterations=warmup_iterations,
        warmup_steps=warmup_steps,
        iterations=iterations,
        chunk_iterations=max(1, config.eval_every // per_iteration),
    )

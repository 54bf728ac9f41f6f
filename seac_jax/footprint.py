"""What a run will need, known before anything is allocated or compiled: memory (train
state, its host copy while a checkpoint is written, the PPO rollout, the evaluation batch),
one checkpoint's size on disk, and what this machine has of both.

The state's size comes from ``jax.eval_shape`` of the run's init and warm-up (traced, never
run), so it is exact for every algorithm and member count; the rollout and evaluation
batches are estimated from their shapes, the rest from measurements (``RUNTIME_BYTES``).
With several processes each one counts the whole state (a checkpoint gathers it).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from typing import NamedTuple

import jax
import numpy as np

from seac_jax.configs import Config

RUNTIME_BYTES = 2 * 10**9
"""JAX's runtime and XLA compiling the run's programs. Measured on the 2-core CPU: SAC at 256
envs peaked at 5.10 GB with a 1.12 GB state and 8.34 GB with 2.24 GB (/usr/bin/time), i.e.
2.9x the state plus 1.9 GB; the model here, 3x plus 2 GB, is above both."""
MEMINFO = "/proc/meminfo"
CGROUP_FILES = ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes")


class Footprint(NamedTuple):
    """Bytes a run needs."""

    state: int
    """The train state (every member's): parameters, optimizer states, replay, env states."""
    checkpoint_copy: int
    """While a checkpoint is written: the host copy of the state and the writer's buffers
    (on a CPU, the same memory as the state)."""
    rollout: int
    """PPO's rollout and its minibatch copies (0 for SAC, whose batches are small)."""
    evaluation: int
    """The evaluation batch: eval_episodes env states and their per-task metrics."""
    checkpoint_file: int
    """One checkpoint on disk (the whole state, uncompressed, and its metadata)."""
    runtime: int = RUNTIME_BYTES
    """JAX, XLA and the compiler's working set."""

    @property
    def memory(self) -> int:
        """Peak memory: all of the above that is resident at once."""
        return self.state + self.checkpoint_copy + self.rollout + self.evaluation + self.runtime


def _bytes(tree) -> int:
    from seac_jax.checkpoint import storage_template

    return sum(int(np.prod(x.shape)) * np.dtype(x.dtype).itemsize for x in jax.tree.leaves(storage_template(tree)))


def footprint(config: Config, member_seeds: Sequence[int] | None = None) -> Footprint:
    """The bytes a run of ``config`` needs (``member_seeds``: each member's seed, for a run
    of several members vmapped)."""
    from seac_jax.algos import make_env
    from seac_jax.programs import state_shape

    members = 1 if member_seeds is None else len(member_seeds)
    state = _bytes(state_shape(config, config.seed if member_seeds is None else list(member_seeds)))
    env = make_env(config)
    # PPO's transitions: obs and next obs, action, log-prob, value, reward, two done flags,
    # advantage, return; the shuffled minibatch order copies the batch once more.
    transition = 4 * (2 * env.observation_size + env.action_size + 7)
    rollout = 2 * getattr(config, "rollout_size", 0) * transition * members
    per_task = _bytes(jax.eval_shape(env.reset, jax.random.key(0))) + 64  # its env state and metrics
    return Footprint(state=state, checkpoint_copy=2 * state, rollout=rollout,
                     evaluation=config.eval_episodes * per_task * members, checkpoint_file=state + 64 * 1024)


def available_memory() -> int | None:
    """Bytes this process may still allocate: the device's free memory on an accelerator,
    else the smaller of the machine's available memory and its cgroup's limit."""
    device = jax.devices()[0]
    if device.platform != "cpu":
        stats = device.memory_stats() or {}
        if "bytes_limit" in stats:
            return int(stats["bytes_limit"]) - int(stats.get("bytes_in_use", 0))
        return None
    limits = []
    try:
        with open(MEMINFO) as f:
            info = {line.split(":")[0]: line.split(":")[1] for line in f}
        limits.append(int(info["MemAvailable"].split()[0]) * 1024)
    except (OSError, KeyError, ValueError):
        pass
    for path in CGROUP_FILES:
        try:
            with open(path) as f:
                text = f.read().strip()
            if text.isdigit() and int(text) < 1 << 60:
                limits.append(int(text))
        except OSError:
            pass
    return min(limits) if limits else None


def disk_free(path: str) -> int:
    """Free bytes on the filesystem that holds ``path`` (or its nearest existing parent)."""
    path = os.path.abspath(path)
    while not os.path.exists(path):
        path = os.path.dirname(path)
    return shutil.disk_usage(path).free


def size(n: int) -> str:
    """Bytes in the unit a person reads (MB, GB)."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} B"


def plan_lines(config: Config, fp: Footprint, available: int | None, disk: int, checkpoint_every: int,
               keep: int, members: int = 1) -> list[str]:
    """What a run will do and need, as ``--dry-run`` prints it."""
    from seac_jax.plan import step_plan

    plan = step_plan(config)
    stored = min(keep + 1, max(1, plan.env_steps // checkpoint_every + 1) if checkpoint_every else 1)
    saves = f"every {checkpoint_every:,} env steps and at the end" if checkpoint_every else "at the end"
    return [
        f"algorithm      {config.algo}, {members} member(s), {config.num_envs:,} envs each",
        f"env steps      {plan.env_steps:,} ({plan.warmup_steps:,} of warm-up, then {plan.iterations:,} iterations "
        f"of {plan.steps_per_iteration:,})",
        f"updates        {plan.total_updates:,}",
        f"evaluations    {plan.chunks:,} of {config.eval_episodes:,} tasks (one per {plan.chunk_iterations:,} "
        "iterations), then the final one",
        f"checkpoints    {saves}, {keep} kept: {size(fp.checkpoint_file)} each, up to {size(stored * fp.checkpoint_file)} "
        f"on disk at once ({size(disk)} free)",
        f"memory         {size(fp.memory)}: train state {size(fp.state)}, its checkpoint copy "
        f"{size(fp.checkpoint_copy)}, rollout {size(fp.rollout)}, evaluation {size(fp.evaluation)}, "
        f"JAX and XLA {size(fp.runtime)} "
        f"({size(available) + ' available' if available is not None else 'available memory unknown'})",
    ]

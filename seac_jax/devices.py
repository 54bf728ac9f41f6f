"""Spreading a batch of envs over local devices: on a CPU, one device per core.

XLA's CPU backend splits one large elementwise kernel over its threads, but most env
kernels are small (a few thousand floats), and for them the hand-off costs more than it
gains: a 2-core run of ``auto_reset_batch`` at 4 096 envs is no faster, and far noisier,
than a 1-core one. Giving JAX one CPU device per core and sharding the env axis over
them (``jax.shard_map``) runs each half of the batch as its own single-core program, so
both cores do useful work without synchronising inside a step. Rows never interact in
env code, so the sharded result is the unsharded one (``tests/test_devices.py``).
"""

from __future__ import annotations

import os
from collections.abc import Callable

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

ENV_AXIS = "envs"
"""The name of the mesh axis envs (and data-parallel batches) are split along."""


def use_cpu_cores(count: int | None = None) -> int:
    """Ask JAX for ``count`` CPU devices (default: one per core); returns how many it has.

    Must run before JAX computes anything (the device count is fixed when the backend
    starts); called later it changes nothing and reports the devices there are.
    """
    want = (os.cpu_count() or 1) if count is None else count
    if want < 1:
        raise ValueError(f"CPU device count must be >= 1, got {want}")
    try:
        jax.config.update("jax_num_cpu_devices", int(want))
    except RuntimeError:
        pass  # The backend already started: keep its devices.
    return len(jax.local_devices())


def env_mesh(num_devices: int | None = None, *, every_process: bool = False) -> Mesh:
    """A 1-D mesh over the first ``num_devices`` devices (default: all) for the env axis.

    The devices are this process's (``jax.local_devices()``), or with ``every_process``
    all processes' (``jax.devices()``), as data-parallel training uses.
    """
    devices = jax.devices() if every_process else jax.local_devices()
    n = len(devices) if num_devices is None else num_devices
    if not 1 <= n <= len(devices):
        whose = "of every process" if every_process else "local"
        raise ValueError(f"devices={n} must be in [1, {len(devices)}] (the {whose} devices JAX sees: "
                         f"{len(devices)} {devices[0].platform.upper()})")
    return Mesh(np.asarray(devices[:n]), (ENV_AXIS,))


def shard_envs(tree, mesh: Mesh):
    """Place a pytree whose leaves all lead with the env axis, split evenly over ``mesh``."""
    n = mesh.devices.size
    for leaf in jax.tree.leaves(tree):
        if leaf.ndim == 0 or leaf.shape[0] % n:
            raise ValueError(f"every leaf must lead with an env axis divisible by {n} devices, got shape {leaf.shape}")
    return jax.device_put(tree, NamedSharding(mesh, P(ENV_AXIS)))


def over_devices(fn: Callable, mesh: Mesh, donate: bool = False) -> Callable:
    """``jit(fn)`` of one argument with its batch split over ``mesh``: each device runs ``fn`` on its share.

    ``fn`` maps a pytree whose leaves lead with the env axis to the same; it must treat
    rows independently (env code does), since each device sees only its own rows.
    ``donate`` lets the output reuse the input's buffers.
    """
    donate_argnums = (0,) if donate else ()
    # check_vma off: env code builds per-row constants (zeros in a loop carry) that the
    # replication checker would have to be told are per-device; rows never mix anyway.
    if mesh.devices.size == 1:
        return jax.jit(fn, donate_argnums=donate_argnums)
    return jax.jit(jax.shard_map(fn, mesh=mesh, in_specs=P(ENV_AXIS), out_specs=P(ENV_AXIS), check_vma=False), donate_argnums=donate_argnums)

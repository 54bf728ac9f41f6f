"""Data-parallel training over devices: one mesh axis, envs and replay split along it,
everything else replicated; XLA's partitioner (GSPMD) inserts the collectives.

The algorithms are written for one device and know nothing of this file but ``spread``.
A program is jitted with the train state's layout (``state_shardings``): each env's state
and replay history live on one device (the env axis of ``env_state`` and of the replay's
rows is split), parameters, optimizer states, counters and keys are replicated. A step of
the envs then runs on every device's own envs; an update's minibatch is gathered from the
devices that hold its transitions and split again (``spread``), so each device computes
the losses of its share and the gradients are all-reduced: N devices train one agent on
the same global batch. Random numbers are layout-independent (``jax_threefry_partitionable``:
each env's and each sample's draw depends on its global index only), so a run on N
devices differs from the run on one only by the order of the sums across devices
(``tests/test_data_parallel.py`` states the tolerance). With several members (seeds x
sweep settings) and a member count divisible by the devices, whole members are laid out
over the devices instead: no collectives at all.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from seac_jax.devices import ENV_AXIS, env_mesh

# Which axis of a state's field is its env axis (after any leading member axis). Every
# trainer state names its per-env parts this way; other leaves are replicated.
ENV_AXIS_OF_FIELD = {"env_state": 0, "replay": 1}


def mesh_over(devices: int | None = None) -> Mesh | None:
    """A 1-D mesh over the first ``devices`` of all processes' devices (default all);
    None for one device, which runs the unsharded programs."""
    mesh = env_mesh(devices, every_process=True)
    return None if mesh.devices.size == 1 else mesh


def _field(path) -> str | None:
    for key in path:
        name = getattr(key, "name", None)
        if name is not None:
            return name
    return None


def members_over_devices(mesh: Mesh | None, members: int | None) -> bool:
    """Whether whole members go to devices (their count divides evenly) rather than envs."""
    return mesh is not None and members is not None and members % mesh.devices.size == 0


def layout_problem(num_envs: int, devices: int, members: int | None = None,
                   names: tuple[str, str] = ("num_envs=", "devices")) -> str | None:
    """Why a run cannot be split over ``devices`` (None: it can); ``names`` are how the
    caller spells the env count and the devices (the CLI: its flags)."""
    envs_name, devices_name = names
    if devices < 1:
        return f"devices={devices} must be >= 1"
    if devices == 1 or (members is not None and members % devices == 0) or num_envs % devices == 0:
        return None
    what = f"{envs_name}{num_envs}" + (f" (or the {members} members)" if members is not None else "")
    return f"{what} must be a multiple of the {devices} {devices_name} to split over them"


def state_shardings(state: Any, mesh: Mesh, members: int | None = None) -> Any:
    """The layout of a (possibly abstract) train state on ``mesh``: per-env fields split on
    their env axis, or with ``members`` dividing the devices, every leaf on its member axis."""
    n = mesh.devices.size
    by_member = members_over_devices(mesh, members)
    lead = 0 if members is None else 1

    def place(path, leaf):
        if by_member:
            return NamedSharding(mesh, P(ENV_AXIS))
        axis = ENV_AXIS_OF_FIELD.get(_field(path))
        if axis is None or np.ndim(leaf) <= lead + axis:
            return NamedSharding(mesh, P())
        size = leaf.shape[lead + axis]
        if size % n:
            raise ValueError(f"{jax.tree_util.keystr(path)} has {size} envs, not divisible by {n} devices; "
                             f"use a num_envs that is a multiple of {n}")
        return NamedSharding(mesh, P(*([None] * (lead + axis)), ENV_AXIS))

    return jax.tree_util.tree_map_with_path(place, state)


def is_key(x: Any) -> bool:
    """Whether ``x`` is an array of typed PRNG keys (which NumPy cannot hold: their key data can)."""
    return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _put(x: Any, sharding: NamedSharding) -> jax.Array:
    """One leaf from host (or one process's device) onto ``sharding``; every process passes the same value."""
    if is_key(x):
        return jax.random.wrap_key_data(jax.device_put(host_value(jax.random.key_data(x)), sharding))
    return jax.device_put(host_value(x), sharding)


class Layout(NamedTuple):
    """Where a run's arrays live: nowhere in particular (``mesh`` None: one device) or on a mesh."""

    mesh: Mesh | None = None
    members: int | None = None
    """How many members a vmapped run has (None: one agent)."""

    def state(self, tree: Any) -> Any:
        """A train state (host arrays, or arrays on one device) laid out as its programs expect."""
        if self.mesh is None:
            return tree
        return jax.tree.map(_put, tree, state_shardings(tree, self.mesh, self.members))

    def replicate(self, tree: Any) -> Any:
        """Inputs every device reads whole (keys, hyperparameters) placed on every device."""
        if self.mesh is None:
            return tree
        return jax.tree.map(lambda x: _put(x, NamedSharding(self.mesh, P())), tree)


def spread(tree: Any, axis: int = 0) -> Any:
    """Split a batch (its ``axis`` in every leaf) over the devices of the mesh being traced
    under; unchanged outside one (a one-device program) or where it does not divide."""
    mesh = jax.sharding.get_abstract_mesh()
    if mesh.empty or ENV_AXIS not in mesh.axis_names:
        return tree
    n = mesh.shape[ENV_AXIS]

    def constrain(x):
        if x.ndim <= axis or x.shape[axis] % n:
            return x
        return jax.lax.with_sharding_constraint(x, P(*([None] * axis), ENV_AXIS))

    return jax.tree.map(constrain, tree)


def per_device(fn: Callable, rows: tuple[bool, ...]) -> Callable:
    """``fn`` run by each device on its own rows, when traced under a mesh (else ``fn``).

    ``rows[i]``: whether argument i leads with the rows (split) or is read whole
    (replicated); every output leads with the rows. For env code, whose rows never
    interact: its loops (the physics's phases, resets of finished envs, an evaluation's
    episodes) then run to each device's own end, with no agreement between devices at every
    iteration, which GSPMD would insert and which costs a network round trip across hosts.
    """

    def call(*args):
        mesh = jax.sharding.get_abstract_mesh()
        if mesh.empty or ENV_AXIS not in mesh.axis_names:
            return fn(*args)
        n = mesh.shape[ENV_AXIS]
        if any(split and jax.tree.leaves(a)[0].shape[0] % n for a, split in zip(args, rows, strict=True)):
            return fn(*args)
        specs = tuple(P(ENV_AXIS) if split else P() for split in rows)
        return jax.shard_map(fn, in_specs=specs, out_specs=P(ENV_AXIS), check_vma=False)(*args)

    return call


def host_value(x: Any) -> np.ndarray:
    """A NumPy copy of an array, also one spread over other processes' devices."""
    if not isinstance(x, jax.Array) or x.is_fully_addressable:
        return np.asarray(x)
    if x.is_fully_replicated:
        return np.asarray(x.addressable_data(0))
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))


def to_host(tree: Any) -> Any:
    """``host_value`` of every leaf."""
    return jax.tree.map(host_value, tree)

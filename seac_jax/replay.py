"""A fixed-capacity replay buffer as pure functions over a dataclass.

The buffer is stored as rows of ``width`` transitions, one row per vectorised env step
(``width`` = the number of envs), so its env axis is an axis of its own: with the envs
split over devices (``seac_jax.data_parallel``) each device keeps its own envs' history.
Slot ``i`` (the order transitions were written) is row ``i // width``, column
``i % width``. Writes are in place (``dynamic_update_slice``; donate the train state to
reuse the memory); sampling is uniform with replacement over the filled slots, O(batch)
per sample.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from seac_jax.types import Transition


@struct.dataclass
class ReplayBuffer:
    """Ring buffer of transitions; ``data`` leaves are shaped (rows, width, ...)."""

    data: Transition
    position: jax.Array
    """Next slot to write (int32, a multiple of the width)."""
    size: jax.Array
    """Number of filled slots (int32), at most the capacity."""

    @property
    def width(self) -> int:
        """Transitions per row: the batch one env step writes (static)."""
        return jax.tree.leaves(self.data)[0].shape[1]

    @property
    def capacity(self) -> int:
        """Number of slots (static)."""
        rows, width = jax.tree.leaves(self.data)[0].shape[:2]
        return rows * width

    def slots(self) -> Transition:
        """The stored transitions with one leading slot axis, in slot order (a reshape)."""
        return jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), self.data)


def replay_init(example: Transition, capacity: int, width: int | None = None) -> ReplayBuffer:
    """An empty buffer whose slots are shaped like ``example`` (one unbatched transition),
    written ``width`` transitions at a time (default: the whole capacity at once)."""
    width = capacity if width is None else width
    if capacity <= 0 or width <= 0 or capacity % width:
        raise ValueError(f"replay capacity ({capacity}) must be a positive multiple of its width ({width})")
    rows = capacity // width
    data = jax.tree.map(lambda x: jnp.zeros((rows, width) + jnp.shape(x), jnp.result_type(x)), example)
    zero = jnp.zeros((), jnp.int32)
    return ReplayBuffer(data, zero, zero)


def replay_add(buffer: ReplayBuffer, batch: Transition) -> ReplayBuffer:
    """Write a batch of transitions (a whole number of rows) at the current position, wrapping around.

    The capacity must be a multiple of the batch size, so a batch never straddles the end
    and one ``dynamic_update_slice`` per leaf writes it.
    """
    n = jax.tree.leaves(batch)[0].shape[0]
    cap, width = buffer.capacity, buffer.width
    if n % width or cap % n:
        raise ValueError(f"a batch of {n} transitions must be a multiple of the width {width} "
                         f"and divide the replay capacity {cap}")
    row = buffer.position // width
    data = jax.tree.map(
        lambda store, x: jax.lax.dynamic_update_slice_in_dim(
            store, x.astype(store.dtype).reshape((n // width, width) + store.shape[2:]), row, axis=0),
        buffer.data,
        batch,
    )
    return ReplayBuffer(data, (buffer.position + n) % cap, jnp.minimum(buffer.size + n, cap))


def replay_sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Transition:
    """Uniform sample with replacement from the filled slots."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    row, column = idx // buffer.width, idx % buffer.width
    return jax.tree.map(lambda x: x[row, column], buffer.data)

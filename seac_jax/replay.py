"""A fixed-capacity replay buffer as pure functions over a dataclass.

Writes are in place (``dynamic_update_slice``; donate the train state to reuse the memory);
sampling is uniform with replacement over the filled slots, O(batch) per sample.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from seac_jax.types import Transition


@struct.dataclass
class ReplayBuffer:
    """Ring buffer of transitions; ``data`` leaves have a leading capacity axis."""

    data: Transition
    position: jax.Array
    """Next slot to write (int32)."""
    size: jax.Array
    """Number of filled slots (int32), at most the capacity."""

    @property
    def capacity(self) -> int:
        """Number of slots (static)."""
        return jax.tree.leaves(self.data)[0].shape[0]


def replay_init(example: Transition, capacity: int) -> ReplayBuffer:
    """An empty buffer whose slots are shaped like ``example`` (one unbatched transition)."""
    if capacity <= 0:
        raise ValueError(f"replay capacity must be positive, got {capacity}")
    data = jax.tree.map(lambda x: jnp.zeros((capacity,) + jnp.shape(x), jnp.result_type(x)), example)
    zero = jnp.zeros((), jnp.int32)
    return ReplayBuffer(data, zero, zero)


def replay_add(buffer: ReplayBuffer, batch: Transition) -> ReplayBuffer:
    """Write a batch of transitions at the current position, wrapping around.

    The capacity must be a multiple of the batch size, so a batch never straddles the end
    and one ``dynamic_update_slice`` per leaf writes it.
    """
    n = jax.tree.leaves(batch)[0].shape[0]
    cap = buffer.capacity
    if cap % n:
        raise ValueError(f"replay capacity {cap} must be a multiple of the batch written ({n})")
    start = buffer.position
    data = jax.tree.map(
        lambda store, x: jax.lax.dynamic_update_slice_in_dim(store, x.astype(store.dtype), start, axis=0),
        buffer.data,
        batch,
    )
    return ReplayBuffer(data, (start + n) % cap, jnp.minimum(buffer.size + n, cap))


def replay_sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Transition:
    """Uniform sample with replacement from the filled slots."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda x: jnp.take(x, idx, axis=0), buffer.data)

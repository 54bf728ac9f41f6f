"""PPO's minibatch shuffle: ``jax.random.permutation``'s exact output, by cheaper sorts.

``jax.random.permutation(key, n)`` sorts ``arange(n)`` by fresh random 32-bit keys, two
rounds for PPO's rollouts, each a stable two-operand sort (keys, values). On XLA's CPU
backend a two-operand sort runs its comparator as a call per comparison, while a sort of
one uint32 array runs natively; on a 32 768-transition rollout the two-operand sorts take
~25 ms an epoch, as long as half the epoch's gradient updates.

A stable argsort of the keys needs no second operand: an element's position in the sorted
order is (how many keys are smaller, then its index), and for n <= 2**16 both fit in one
uint32, so two one-operand sorts and a binary search give the same order (equal keys
keep their index order, as the stable sort keeps them). The result is bit for bit
``jax.random.permutation``'s, so training with it is the same run.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

PACKED_LIMIT = 1 << 16
"""Largest n whose (rank, index) pair fits in one uint32; above it the plain permutation runs."""
SORTS_SLOWLY = ("cpu",)
"""Backends whose two-operand sorts are the slow ones; elsewhere the plain permutation runs (the
same result: only its cost was measured, on CPU)."""


def stable_argsort(keys: jax.Array) -> jax.Array:
    """The indices that sort a 1-D uint32 array, equal keys in index order (``len(keys) <= 2**16``)."""
    n = keys.shape[0]
    if n > PACKED_LIMIT:
        raise ValueError(f"stable_argsort packs (rank, index) into 32 bits: n={n} exceeds {PACKED_LIMIT}")
    bits = max(1, (n - 1).bit_length())
    # The count of smaller keys is increasing in the key and equal for equal keys.
    below = jnp.searchsorted(jnp.sort(keys), keys, side="left").astype(jnp.uint32)
    packed = (below << bits) | jnp.arange(n, dtype=jnp.uint32)
    return (jnp.sort(packed) & jnp.uint32((1 << bits) - 1)).astype(jnp.int32)


def _rounds(n: int) -> int:
    """Sorting rounds of ``jax.random.permutation`` for n elements (its heuristic: 3 log n / log 2**32)."""
    return int(np.ceil(3 * np.log(max(1, n)) / np.log(np.iinfo(np.uint32).max)))


def permutation(key: jax.Array, n: int) -> jax.Array:
    """``jax.random.permutation(key, n)``, the same array, ~3x sooner on CPU for n <= 2**16."""
    if n > PACKED_LIMIT or jax.default_backend() not in SORTS_SLOWLY:
        return jax.random.permutation(key, n)
    x = jnp.arange(n)
    for _ in range(_rounds(n)):
        key, sub = jax.random.split(key)
        x = x[stable_argsort(jax.random.bits(sub, (n,), jnp.uint32))]
    return x

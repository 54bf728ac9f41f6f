"""seac_jax.shuffle: the same permutation as jax.random.permutation, bit for bit, and a
stable argsort that keeps equal keys in index order."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seac_jax.shuffle import PACKED_LIMIT, permutation, stable_argsort


# A few sizes (each compiles its own programs), odd and even, below and at powers of two.
SIZES = [1, 2, 3, 7, 100, 1023, 1024, 2049]


@given(st.sampled_from(SIZES), st.integers(0, 2**31 - 1))
@settings(max_examples=40, deadline=None)
def test_permutation_is_jaxs_bit_for_bit(n, seed):
    key = jax.random.key(seed)
    np.testing.assert_array_equal(permutation(key, n), jax.random.permutation(key, n))


def _first_round_ties(key: jax.Array, n: int) -> bool:
    """Whether the first sort of jax.random.permutation(key, n) meets equal 32-bit keys."""
    bits = np.asarray(jax.random.bits(jax.random.split(key)[1], (n,), jnp.uint32))
    return len(np.unique(bits)) < n


@pytest.mark.parametrize("n", [32768, PACKED_LIMIT])  # PPO's default rollout, and the largest packed size
def test_permutation_at_ppos_rollout_size_and_the_packing_limit(n):
    # Seeds 0-2, and the first seed whose first round meets equal keys (at these sizes ~0.1-0.5 pairs a round).
    tied = next(s for s in range(100) if _first_round_ties(jax.random.key(s), n))
    for seed in (0, 1, 2, tied):
        key = jax.random.key(seed)
        ours = permutation(key, n)
        assert ours.dtype == jax.random.permutation(key, n).dtype
        np.testing.assert_array_equal(ours, jax.random.permutation(key, n))


def test_permutation_takes_raw_keys_and_leaves_large_n_to_jax(monkeypatch):
    raw = jax.random.PRNGKey(7)
    for n in (1000, 32768):
        np.testing.assert_array_equal(permutation(raw, n), jax.random.permutation(raw, n))
    big = PACKED_LIMIT + 1  # (rank, index) no longer fit in 32 bits: jax's own sorts run
    with pytest.raises(ValueError, match=f"n={big} exceeds {PACKED_LIMIT}"):
        stable_argsort(jnp.zeros(big, jnp.uint32))
    calls = []
    monkeypatch.setattr(jax.random, "permutation", lambda key, n: calls.append(n) or jnp.arange(n))
    permutation(raw, big)
    permutation(raw, PACKED_LIMIT)
    assert calls == [big]


@given(st.sampled_from(SIZES).flatmap(lambda n: st.lists(st.integers(0, 6), min_size=n, max_size=n)))
@settings(max_examples=40, deadline=None)
def test_stable_argsort_keeps_equal_keys_in_index_order(values):
    # Keys from a handful of values: ties everywhere, where a plain argsort may reorder them.
    keys = jnp.asarray(values, jnp.uint32)
    expected = jax.lax.sort_key_val(keys, jnp.arange(len(values)), is_stable=True)[1]
    np.testing.assert_array_equal(stable_argsort(keys), expected)
    np.testing.assert_array_equal(stable_argsort(keys), np.argsort(np.asarray(values), kind="stable"))


def test_stable_argsort_of_the_extreme_keys():
    keys = jnp.asarray([2**32 - 1, 0, 2**32 - 1, 1, 0], jnp.uint32)
    np.testing.assert_array_equal(stable_argsort(keys), [1, 4, 3, 0, 2])


def test_permutation_jitted_and_vmapped_is_the_same():
    keys = jax.random.split(jax.random.key(3), 4)
    batched = jax.jit(jax.vmap(lambda k: permutation(k, 4096)))(keys)
    for k, row in zip(keys, batched, strict=True):
        np.testing.assert_array_equal(row, jax.random.permutation(k, 4096))

"""The phase loop for a batch of bodies, the row gather/scatter helpers it is built on, and
the helpers of the ``custom_vmap`` rules that route ``jax.vmap`` to batched code.

XLA on CPU computes every branch for every element, so under a plain ``jax.vmap`` the
exact event solve and the phases after the first would cost all bodies what only a few
need. ``integrate_batch`` gathers the rows that need them instead (``over_flagged``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from seac_jax.env_params import EnvParams
from seac_jax.physics.phases import Piece, integrate, phase_core, phase_finish, start_piece, still_running
from seac_jax.trace_cache import trace_cache


# integrate_batch gathers 1/_CHUNK_DIVISOR of the batch at a time for the rare work
# (measured on the benchmark's policy: 5% of bodies need the event solve, 15% a
# second phase, <0.5% a third).
_CHUNK_DIVISOR = 16
# Below this batch size integrate_batch is plain vmap (compile time over speed).
_SMALL_BATCH = 128

# Traced once, batched once per size that vmaps them (the batch, the gathered chunks).
_phase_core = trace_cache(phase_core, static_argnames="with_events")
_phase_finish = trace_cache(phase_finish, static_argnames=("with_events", "exact"))
_integrate = trace_cache(integrate, static_argnames="with_events")
_start_piece = trace_cache(start_piece)


def take_rows(tree, idx):
    """Rows ``idx`` of every leaf; an out-of-range index reads the last row (padding)."""
    return jax.tree.map(lambda a: jnp.take(a, idx, axis=0, mode="clip"), tree)


def put_rows(tree, idx, values):
    """Every leaf with rows ``idx`` set from ``values``; writes to an out-of-range index are dropped."""
    return jax.tree.map(lambda a, v: a.at[idx].set(v, mode="drop"), tree, values)


def broadcast_unbatched(axis_size: int, in_batched, args):
    """``args`` with every leaf a ``custom_vmap`` rule got unbatched given the batch axis too."""
    return jax.tree.map(lambda x, b: x if b else jnp.broadcast_to(x, (axis_size, *jnp.shape(x))), args, in_batched)


def all_batched(out):
    """A ``custom_vmap`` rule's return value: ``out`` with every leaf batched."""
    return out, jax.tree.map(lambda _: True, out)


def plain_vmap_rule(fun, axis_size: int, in_batched, *args):
    """A ``custom_vmap`` rule's fallback: ``jax.vmap(fun)`` over the batched leaves; all outputs batched."""
    in_axes = tuple(jax.tree.map(lambda b: 0 if b else None, b) for b in in_batched)
    return all_batched(jax.vmap(fun, in_axes=in_axes, axis_size=axis_size)(*args))


def over_flagged(flags, chunk: int, update, carry):
    """Apply ``update(carry, idx)`` to the flagged rows, ``chunk`` indices at a time.

    ``idx`` lists flagged rows, padded with the out-of-range index ``len(flags)`` (reads
    of it are clipped, writes dropped). One pass when at most ``chunk`` are flagged.
    """
    n = flags.shape[0]

    def body(state):
        flags, carry = state
        idx = jnp.nonzero(flags, size=chunk, fill_value=n)[0]
        return flags.at[idx].set(False, mode="drop"), update(carry, idx)

    return jax.lax.while_loop(lambda state: jnp.any(state[0]), body, (flags, carry))[1]


def _phase_batch(params: EnvParams, piece: Piece, force, duration, goal, obstacle, with_events: bool) -> Piece:
    """``jax.vmap(phase)``: the fast path for all rows, the exact event solve only where needed."""
    n = force.shape[0]
    core = jax.vmap(lambda p, f, d, g, o: _phase_core(params, p, f, d, g, o, with_events))(piece, force, duration, goal, obstacle)
    fast = jax.vmap(lambda p, c, g, o: _phase_finish(params, p, c, g, o, with_events, exact=False))(piece, core, goal, obstacle)
    exact_fn = jax.vmap(lambda p, c, g, o: _phase_finish(params, p, c, g, o, with_events, exact=True))

    def exact_rows(out, idx):
        return put_rows(out, idx, exact_fn(take_rows(piece, idx), take_rows(core, idx), take_rows(goal, idx), take_rows(obstacle, idx)))

    return over_flagged(core.needs_events, max(1, n // _CHUNK_DIVISOR), exact_rows, fast)


def integrate_batch(params: EnvParams, pos, vel, force, duration, goal, obstacle, with_events: bool = True) -> Piece:
    """``jax.vmap(integrate)`` over a batch, doing the costly work only where it is needed.

    Here the first phase's fast path runs for all; the bodies whose path may touch
    something, and later the bodies that still have time left, are gathered (1/16 of
    the batch at a time) and only they run the rest. Each body's arithmetic is that of
    ``integrate`` (XLA may round the separately compiled code differently, ~1e-6).
    Batches under 128 bodies are plain vmap (the gathered path is faster from ~32
    bodies on, but compiles ~5 s longer).
    """
    n = pos.shape[0]
    if n < _SMALL_BATCH:
        # Few bodies: one copy of the phase code compiles ~5 s faster (tests, small runs).
        return jax.vmap(lambda p, v, f, d, g, o: _integrate(params, p, v, f, d, g, o, with_events=with_events))(pos, vel, force, duration, goal, obstacle)
    m = max(1, n // _CHUNK_DIVISOR)
    piece = jax.vmap(_start_piece)(pos, vel, duration)
    piece = _phase_batch(params, piece, force, duration, goal, obstacle, with_events)

    def phase_rows(piece, idx):
        sub = _phase_batch(params, take_rows(piece, idx), take_rows(force, idx), take_rows(duration, idx), take_rows(goal, idx), take_rows(obstacle, idx), with_events)
        return put_rows(piece, idx, sub)

    def later_phase(_, piece):
        return over_flagged(still_running(piece, duration), m, phase_rows, piece)

    return jax.lax.fori_loop(0, params.substeps - 1, later_phase, piece)

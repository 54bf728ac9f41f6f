"""``trace_cache``: ``jax.jit`` used to trace a function once and reuse the trace, inside
the programs that are jitted at the top.

Nested in a jitted program, a jitted function is traced once per input shapes and
dtypes, and under ``jax.vmap`` its jaxpr is batched once per batch size; every other call
site reuses them instead of running its Python again. XLA inlines the calls: the env's
outputs and SEAC's and SAC's training stayed bit-identical, though XLA may round a
program's other parts differently (PPO's weights moved by round-off). Tracing the
env's physics under its several vmaps (the training batch, the gathered chunks, the
evaluation batch) was most of the time to lower a trainer's programs (docs/physics.md).
"""

from __future__ import annotations

from collections.abc import Callable

import jax


def trace_cache(fun: Callable, **jit_kwargs) -> Callable:
    """``fun`` traced once per input shapes, and batched once per ``vmap`` size (``jax.jit(fun, **jit_kwargs)``)."""
    return jax.jit(fun, **jit_kwargs)

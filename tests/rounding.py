"""Programs compiled as users' are and without XLA's backend (LLVM) optimisation.

The event solvers' answers must not hang on how a compilation rounds float32: compiled at
``xla_backend_optimization_level`` 0 the rounding differs, which once sent converged
Newton iterates to a bracket's midpoint (``seac_jax.physics.brackets``). The phase-end and
wall-contact tests run their programs both ways.
"""

from __future__ import annotations

import jax

COMPILATIONS = {"default": {}, "llvm-level-0": {"xla_backend_optimization_level": 0}}


def run_compiled(fun, *args, compilation: str):
    """``jax.jit(fun)(*args)``, compiled with the named compilation's XLA options."""
    return jax.jit(fun).lower(*args).compile(compiler_options=COMPILATIONS[compilation])(*args)

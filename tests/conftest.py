"""Suite-wide JAX settings: strict promotion catches (B,) vs (B, 1) and dtype bugs."""

import jax

jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")

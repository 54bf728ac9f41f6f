"""Suite-wide JAX settings: strict promotion catches (B,) vs (B, 1) and dtype bugs.

Two CPU devices, so that sharding env batches over devices (``seac_jax.devices``) is
tested in-process; everything else runs on the first, as it would alone.
"""

import os

import jax

# The suite leaves the user's compilation cache alone (tests/test_compilation_cache.py
# turns it on in its own processes); subprocesses inherit this.
os.environ["SEAC_JAX_COMPILATION_CACHE"] = "off"

jax.config.update("jax_num_cpu_devices", 2)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")

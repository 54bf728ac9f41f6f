"""Suite-wide JAX settings: strict promotion catches (B,) vs (B, 1) and dtype bugs.

Two CPU devices, so that sharding env batches over devices (``seac_jax.devices``) is
tested in-process; everything else runs on the first, as it would alone.

One persistent compilation cache for the whole run (this process and the CLI runs it starts
in subprocesses, through the environment): many tests build the same tiny programs from
fresh closures, which jit alone would compile again each time.
"""

import os
import tempfile

import jax

os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", tempfile.mkdtemp(prefix="seac_jax_tests_xla_"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))
jax.config.update("jax_persistent_cache_min_entry_size_bytes", int(os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"]))
jax.config.update("jax_num_cpu_devices", 2)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")

"""Suite-wide JAX settings: strict promotion catches (B,) vs (B, 1) and dtype bugs; one
compilation cache for the session.

Two CPU devices, so that sharding env batches over devices (``seac_jax.devices``) is
tested in-process; everything else runs on the first, as it would alone.
"""

import atexit
import os
import shutil
import tempfile

import jax

# One compilation cache for the whole session, in a fresh temporary directory (the
# user's own cache is left alone): many tests build the same env and trainer programs,
# and the session and its subprocesses then compile each one once. Subprocesses
# inherit it through the environment variable. SEAC_JAX_TEST_CACHE names a directory to
# use instead, kept afterwards (.ci/run shares one between the default and slow runs).
_SESSION_CACHE = os.environ.get("SEAC_JAX_TEST_CACHE") or tempfile.mkdtemp(prefix="seac_jax_tests_xla_")
if not os.environ.get("SEAC_JAX_TEST_CACHE"):
    atexit.register(shutil.rmtree, _SESSION_CACHE, ignore_errors=True)
os.environ["SEAC_JAX_COMPILATION_CACHE"] = _SESSION_CACHE
jax.config.update("jax_compilation_cache_dir", _SESSION_CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.3)

jax.config.update("jax_num_cpu_devices", 2)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")

# In-process counts of the session cache's use, for the summary at the end of the run.
_CACHE_EVENTS = {"/jax/compilation_cache/compile_requests_use_cache": 0, "/jax/compilation_cache/cache_hits": 0}


def _count_cache_event(event, **_):
    if event in _CACHE_EVENTS:
        _CACHE_EVENTS[event] += 1


jax.monitoring.register_event_listener(_count_cache_event)


def pytest_terminal_summary(terminalreporter):
    """One line: how many programs this process loaded from the session cache and compiled."""
    requests, hits = _CACHE_EVENTS.values()
    terminalreporter.write_line(f"compilation cache (this process): {hits} programs loaded, {requests - hits} compiled")


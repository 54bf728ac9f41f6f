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
import pytest

from seac_jax import compilation_cache

# One compilation cache for the whole session, in a fresh temporary directory (the
# user's own cache is left alone): many tests build the same env and trainer programs,
# and the session and its subprocesses then compile each one once. Subprocesses
# inherit it through the environment variable. SEAC_JAX_TEST_CACHE names a directory to
# use instead, kept afterwards (.ci/run shares one between its runs; JAX keys each program by
# the XLA flags too, so a run loads only what one with the same flags compiled).
_SESSION_CACHE = os.environ.get("SEAC_JAX_TEST_CACHE") or tempfile.mkdtemp(prefix="seac_jax_tests_xla_")
if not os.environ.get("SEAC_JAX_TEST_CACHE"):
    atexit.register(shutil.rmtree, _SESSION_CACHE, ignore_errors=True)
os.environ[compilation_cache.ENV_VAR] = _SESSION_CACHE
# As a run turns it on (with its size limit: JAX then writes each entry's -atime file, without
# which every CLI subprocess's start would remove the entry as unfinished), and for
# programs down to 0.3 s, which the tests compile by the hundred.
compilation_cache.enable(_SESSION_CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.3)

jax.config.update("jax_num_cpu_devices", 2)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")

# In-process counts of the session cache's use, for the summary at the end of the run.
compilation_cache.cache_use()


def pytest_sessionfinish(session):
    """Under pytest-xdist, a worker hands its cache counts to the controller."""
    if hasattr(session.config, "workeroutput"):
        session.config.workeroutput["compilation_cache"] = list(compilation_cache.cache_use())


_WORKER_COUNTS: list[list[int]] = []


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """pytest-xdist's controller collects each worker's cache counts."""
    counts = getattr(node, "workeroutput", {}).get("compilation_cache")
    if counts is not None:
        _WORKER_COUNTS.append(counts)


def pytest_terminal_summary(terminalreporter):
    """One line: how many programs the test processes loaded from the session cache and compiled."""
    counts = _WORKER_COUNTS or [list(compilation_cache.cache_use())]
    loaded, compiled = (sum(c[i] for c in counts) for i in range(2))
    where = f"{len(_WORKER_COUNTS)} workers" if _WORKER_COUNTS else "this process"
    terminalreporter.write_line(f"compilation cache ({where}): {loaded} programs loaded, {compiled} compiled")

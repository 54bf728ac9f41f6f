"""JAX's persistent compilation cache, on by default for training: where it lives, how to
turn it off, and the lock that makes two runs starting at once safe.

A second run of a config (another seed, another learning rate, another run length, a resume) then loads its
programs from disk instead of compiling them again. The directory is
``$XDG_CACHE_HOME/seac_jax/xla/<cpu>`` (``~/.cache/seac_jax/xla/<cpu>``), one per kind of
CPU (``host_cpu``): JAX's cache keys leave the CPU out, so a home directory shared by
machines with different CPUs would hand one machine programs compiled for another's
instruction set (code using an extension the host lacks faults with SIGILL; XLA's own
warning about this is no guide, as it fires for every loaded program, see ``seac_jax/__init__.py``). The environment variable
``SEAC_JAX_COMPILATION_CACHE`` names another directory, or turns the cache off with
``off`` (also ``0``, ``false``, ``no``, or empty). A size limit makes JAX guard every read
and write with a file lock, so concurrent runs never see a half-written entry.

JAX writes an entry's program, then its ``-atime`` file. A process killed between the two,
or a write cut short by a full disk, leaves a program without one: perhaps truncated, and
JAX's size accounting then fails on it at every later write, so no run could add to the
cache again (each compilation printing "Error writing persistent compilation cache
entry"). ``enable`` removes such entries first, under JAX's own lock. JAX writes no
``-atime`` files at all without a size limit, so a directory shared with processes that
set ``jax_compilation_cache_dir`` themselves should also get ``enable``'s limit (as the
tests' ``conftest.py`` does), or their entries count as unfinished here.
"""

from __future__ import annotations

import os
import sys
from typing import NamedTuple

ENV_VAR = "SEAC_JAX_COMPILATION_CACHE"
OFF_VALUES = ("", "0", "off", "false", "no")
# Entries are a few MB each; the limit keeps the cache from growing without bound.
MAX_SIZE_BYTES = 2 * 1024**3
# Programs that compile faster than this are not worth a disk read (JAX's default is 1 s).
MIN_COMPILE_SECONDS = 0.5
# The names JAX's LRU cache gives an entry's two files, and its lock (jax/_src/lru_cache.py).
PROGRAM_SUFFIX, ATIME_SUFFIX, LOCK_FILE = "-cache", "-atime", ".lockfile"
LOCK_TIMEOUT_S = 10.0
# JAX's monitoring events: one per compilation that consults the cache, one per program it
# loads, one per program it writes (its "cache_misses": compiled, and slow enough to keep).
REQUEST_EVENT = "/jax/compilation_cache/compile_requests_use_cache"
HIT_EVENT = "/jax/compilation_cache/cache_hits"
WRITE_EVENT = "/jax/compilation_cache/cache_misses"
# The /proc/cpuinfo lines that say which code a CPU runs (x86: model and flags; ARM: part and features).
CPUINFO_FIELDS = ("model name", "flags", "CPU implementer", "CPU part", "Features")


def default_directory() -> str:
    """The cache directory of this CPU under the user's cache (``$XDG_CACHE_HOME`` or ``~/.cache``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "seac_jax", "xla", host_cpu())


def host_cpu(cpuinfo: str = "/proc/cpuinfo") -> str:
    """This CPU's kind as a directory name: its architecture and a short hash of its model
    and instruction-set flags (read from ``cpuinfo``; ``platform.processor()`` where there
    is none), so machines that compile different code get different directories."""
    import hashlib
    import platform

    described = platform.processor()
    try:
        with open(cpuinfo) as f:
            lines = {line.strip() for line in f if line.startswith(CPUINFO_FIELDS)}
        described = "\n".join(sorted(lines)) or described
    except OSError:
        pass
    return f"{platform.machine() or 'cpu'}-{hashlib.sha256(described.encode()).hexdigest()[:12]}"


def configured_directory() -> str | None:
    """The directory ``SEAC_JAX_COMPILATION_CACHE`` asks for (the default when unset), or
    None when it turns the cache off."""
    value = os.environ.get(ENV_VAR)
    if value is None:
        return default_directory()
    if value.strip().lower() in OFF_VALUES:
        return None
    return os.path.expanduser(value)


def enable(directory: str | None = None) -> str | None:
    """Turn the persistent cache on at ``directory`` (default: ``configured_directory()``);
    returns the directory used, or None when it is off.

    A directory the user already gave JAX (``jax_compilation_cache_dir``) is kept as it is.
    One that cannot be created leaves the cache off, with a one-line warning naming it
    (a cache is an optimisation: the run goes on without it).
    """
    import jax

    current = jax.config.jax_compilation_cache_dir
    if current:
        return current
    directory = directory if directory is not None else configured_directory()
    if directory is None:
        return None
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as err:
        print(f"warning: compilation cache off: cannot create {directory!r} ({err.strerror}); "
              f"set {ENV_VAR} to a writable directory or 'off'", file=sys.stderr)
        return None
    remove_unfinished_entries(directory)
    jax.config.update("jax_compilation_cache_dir", directory)
    jax.config.update("jax_compilation_cache_max_size", MAX_SIZE_BYTES)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    return directory


def remove_unfinished_entries(directory: str) -> list[str]:
    """Delete the programs in ``directory`` whose write never finished (no ``-atime`` file
    beside them), holding the lock JAX takes for its own reads and writes; the names removed.
    A lock held too long by another process leaves the directory as it is."""
    import filelock

    try:
        with filelock.FileLock(os.path.join(directory, LOCK_FILE), timeout=LOCK_TIMEOUT_S):
            names = set(os.listdir(directory))
            unfinished = [n for n in names if n.endswith(PROGRAM_SUFFIX)
                          and n.removesuffix(PROGRAM_SUFFIX) + ATIME_SUFFIX not in names]
            for name in unfinished:
                os.remove(os.path.join(directory, name))
    except (filelock.Timeout, OSError):
        return []
    return sorted(unfinished)


class CacheUse(NamedTuple):
    """Programs this process took from the persistent cache and compiled, since counting began."""

    loaded: int
    """Programs read from the cache instead of compiled."""
    compiled: int
    """Programs compiled (the cache on but without them); none are counted with the cache off."""
    written: int
    """Of those, the programs written to the cache (the others compiled faster than its minimum)."""

    def since(self, earlier: CacheUse) -> CacheUse:
        """The programs counted after ``earlier``."""
        return CacheUse(*(now - then for now, then in zip(self, earlier)))


_EVENTS = {REQUEST_EVENT: 0, HIT_EVENT: 0, WRITE_EVENT: 0}
_COUNTING = False


def _count(event: str, **_) -> None:
    if event in _EVENTS:
        _EVENTS[event] += 1


def cache_use() -> CacheUse:
    """This process's cache use so far (counting starts at the first call)."""
    global _COUNTING
    if not _COUNTING:
        import jax

        jax.monitoring.register_event_listener(_count)
        _COUNTING = True
    hits = _EVENTS[HIT_EVENT]
    return CacheUse(hits, _EVENTS[REQUEST_EVENT] - hits, _EVENTS[WRITE_EVENT])

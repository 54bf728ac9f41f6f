"""The persistent compilation cache: where it lives, how it is turned off, that two runs
can fill it at once, and that a later process loads every program from it (compiling
nothing) and trains bit-identically."""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import pytest

from seac_jax import compilation_cache as cache

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# A tiny run in a fresh interpreter: its final parameters and how many programs JAX loaded
# from the persistent cache and wrote to it.
RUN = """
import json, sys
import jax, numpy as np
from seac_jax.compilation_cache import cache_use
from seac_jax.loop import train
from tests.tiny import tiny_config
before = cache_use()
state, history = train(tiny_config("seac"), checkpoint_every=None)
use = cache_use().since(before)
leaves = [np.asarray(x).tolist() for x in jax.tree.leaves(state.actor_params)]
print("RESULT " + json.dumps({"hits": use.loaded, "written": use.written, "actor": leaves, "eval": history[-1]["eval"]}))
"""


def _run(home, cache_value: str | None = None) -> subprocess.Popen:
    """Start the tiny run with ``home`` as the user's cache home and ``cache_value`` (None: unset)."""
    env = {**os.environ, "XDG_CACHE_HOME": str(home), "PYTHONPATH": ROOT}
    env.pop(cache.ENV_VAR, None)
    if cache_value is not None:
        env[cache.ENV_VAR] = cache_value
    return subprocess.Popen([sys.executable, "-c", RUN], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _result(process: subprocess.Popen) -> dict:
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err[-3000:]
    line = next(x for x in out.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


@pytest.fixture
def no_jax_cache():
    """JAX with no cache directory set (the suite's own session cache put back after)."""
    import jax

    saved = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", None)
    yield
    jax.config.update("jax_compilation_cache_dir", saved)


def test_directory_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv(cache.ENV_VAR, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.configured_directory() == os.path.join(str(tmp_path), "seac_jax", "xla", cache.host_cpu())
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache.configured_directory() == os.path.join(os.path.expanduser("~"), ".cache", "seac_jax", "xla", cache.host_cpu())
    for off in ("off", "OFF", "0", "false", "no", ""):
        monkeypatch.setenv(cache.ENV_VAR, off)
        assert cache.configured_directory() is None
    monkeypatch.setenv(cache.ENV_VAR, str(tmp_path / "mine"))
    assert cache.configured_directory() == str(tmp_path / "mine")


def test_each_kind_of_cpu_has_its_own_directory(tmp_path):
    def cpu(*lines):
        path = tmp_path / f"cpuinfo{len(list(tmp_path.iterdir()))}"
        path.write_text("".join(f"processor\t: {i}\n{line}\n\n" for i, line in enumerate(lines)))
        return cache.host_cpu(str(path))

    zen = "model name\t: AMD EPYC 9B14\nflags\t\t: fpu avx2 avx512f"
    one, four = cpu(zen), cpu(zen, zen, zen, zen)
    assert one == four == cpu(zen)  # one name per CPU kind, however many cores
    assert cpu("model name\t: AMD EPYC 9B14\nflags\t\t: fpu avx2") != one  # without avx512f
    assert cpu("model name\t: Intel Xeon 8481C\nflags\t\t: fpu avx2 avx512f") != one
    assert cache.host_cpu(str(tmp_path / "missing")).startswith(platform.machine() or "cpu")
    assert cpu(zen + "\ncpu MHz\t\t: 2450.000") == cpu(zen + "\ncpu MHz\t\t: 3700.123") == one  # the clock is not a kind
    assert re.fullmatch(r"[\w.-]+-[0-9a-f]{12}", one)


def test_off_leaves_jax_alone(monkeypatch, no_jax_cache):
    import jax

    monkeypatch.setenv(cache.ENV_VAR, "off")
    assert cache.enable() is None
    assert not jax.config.jax_compilation_cache_dir


def test_a_directory_that_cannot_be_made_leaves_the_cache_off_with_a_warning(monkeypatch, tmp_path, capsys, no_jax_cache):
    import jax

    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    monkeypatch.setenv(cache.ENV_VAR, str(blocker / "xla"))
    assert cache.enable() is None
    assert not jax.config.jax_compilation_cache_dir
    err = capsys.readouterr().err
    assert str(blocker / "xla") in err and cache.ENV_VAR in err


def test_a_directory_already_given_to_jax_is_kept(monkeypatch, tmp_path, no_jax_cache):
    import jax

    jax.config.update("jax_compilation_cache_dir", str(tmp_path / "given"))
    monkeypatch.setenv(cache.ENV_VAR, str(tmp_path / "other"))
    assert cache.enable() == str(tmp_path / "given")
    assert jax.config.jax_compilation_cache_dir == str(tmp_path / "given")
    assert not (tmp_path / "other").exists()


@pytest.mark.slow
def test_two_runs_at_once_share_an_empty_cache_and_a_third_loads_every_program(tmp_path):
    directory = tmp_path / "seac_jax" / "xla"  # the default directory under this cache home
    first, second = _run(tmp_path), _run(tmp_path)
    a, b = _result(first), _result(second)
    assert a["written"] + b["written"] >= 4, (a, b)
    entries = sorted(os.listdir(directory))
    warm = _result(_run(tmp_path))
    assert warm["written"] == 0 and warm["hits"] >= 4, warm
    assert sorted(os.listdir(directory)) == entries  # the warm run wrote nothing new
    assert a["actor"] == b["actor"] == warm["actor"] and a["eval"] == b["eval"] == warm["eval"]


# A run starting on a cache directory: compile one program with warnings as errors (JAX
# warns, instead of raising, when it cannot write an entry).
WRITE = """
import warnings
import jax, jax.numpy as jnp
from seac_jax import compilation_cache
compilation_cache.enable()
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
warnings.simplefilter("error")
jax.jit(lambda x: jnp.sin(x) * 3.25 + 0.125).lower(jnp.ones(7)).compile()
"""


def test_an_entry_whose_write_never_finished_is_removed_and_the_cache_takes_new_ones(tmp_path):
    # A program cut short by a full disk (no -atime file written after it) beside a whole entry.
    (tmp_path / "jit_a-1234-cache").write_bytes(b"\x00" * 600)
    (tmp_path / "jit_b-5678-cache").write_bytes(b"whole")
    (tmp_path / "jit_b-5678-atime").write_bytes((1).to_bytes(8, "little"))
    env = {**os.environ, cache.ENV_VAR: str(tmp_path), "PYTHONPATH": ROOT}
    # Before the repair JAX failed every write to such a directory ("Error writing persistent
    # compilation cache entry"); the run removes the unfinished entry and writes its own.
    done = subprocess.run([sys.executable, "-c", WRITE], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert not (tmp_path / "jit_a-1234-cache").exists()
    assert (tmp_path / "jit_b-5678-cache").read_bytes() == b"whole" and (tmp_path / "jit_b-5678-atime").exists()
    new = [p.name for p in tmp_path.iterdir() if p.name.endswith("-cache") and not p.name.startswith("jit_b")]
    assert new and all((tmp_path / (n.removesuffix("-cache") + "-atime")).exists() for n in new)
    assert cache.remove_unfinished_entries(str(tmp_path)) == []


def test_cache_use_counts_a_program_compiled_then_loaded():
    offset = float(time.time_ns() % 1_000_003)  # a program no earlier session cached

    def cache_use_probe(x):
        return jnp.tan(x) * 0.625 + offset

    previous = jax.config.jax_persistent_cache_min_compile_time_secs
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    try:
        uses = []
        for _ in range(2):
            jax.clear_caches()  # the second compilation must come from the disk, not from memory
            before = cache.cache_use()
            jax.jit(cache_use_probe).lower(jax.ShapeDtypeStruct((13,), jnp.float32)).compile()
            uses.append(cache.cache_use().since(before))
    finally:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", previous)
    assert uses == [cache.CacheUse(loaded=0, compiled=1, written=1), cache.CacheUse(loaded=1, compiled=0, written=0)]


def test_the_sessions_own_entries_outlive_a_run_started_on_its_cache():
    # The tests' processes and their CLI subprocesses share one cache: an entry this process
    # writes must have the -atime file a run's start looks for, or that start removes it.
    directory = jax.config.jax_compilation_cache_dir
    assert directory == os.environ[cache.ENV_VAR]

    def session_cache_probe(x):
        return jnp.cos(x) * 1.75 - 0.5

    previous = jax.config.jax_persistent_cache_min_compile_time_secs
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    try:
        jax.jit(session_cache_probe).lower(jnp.ones(11)).compile()
    finally:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", previous)
    mine = [n for n in os.listdir(directory) if n.startswith("jit_session_cache_probe-") and n.endswith("-cache")]
    assert mine
    done = subprocess.run([sys.executable, "-c", WRITE], cwd=ROOT, env={**os.environ, "PYTHONPATH": ROOT},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert all(os.path.exists(os.path.join(directory, n)) for n in mine)

"""Calling a benchmark's function in a fresh Python interpreter: nothing compiled, traced or
cached in memory, so what it measures is what a new process of a user's pays."""

from __future__ import annotations

import json
import os
import subprocess
import sys

RESULT_PREFIX = "RESULT "
DEVICE_COUNT_FLAG = "--xla_force_host_platform_device_count"


def with_cpu_devices(count: int | None, environ: dict[str, str] | None = None) -> dict[str, str]:
    """A child's environment (from ``environ``, default ours) whose XLA_FLAGS give ``count``
    CPU devices (None: one, JAX's default; JAX_NUM_CPU_DEVICES, if set, overrides it), every
    other XLA flag kept as it was."""
    env = dict(os.environ if environ is None else environ)
    flags = [f for f in env.get("XLA_FLAGS", "").split() if f.split("=", 1)[0].lstrip("-") != DEVICE_COUNT_FLAG.lstrip("-")]
    if count is not None:
        flags.append(f"{DEVICE_COUNT_FLAG}={count}")
    if flags:
        env["XLA_FLAGS"] = " ".join(flags)
    else:
        env.pop("XLA_FLAGS", None)
    return env


def call_in_fresh_process(module: str, function: str, *args, env: dict[str, str] | None = None) -> dict:
    """``module.function(*args)`` in a new interpreter (with environment ``env``, default ours);
    its JSON-serialisable result.

    ``args`` are literals (str, int, finite float, bool, None, tuples and lists of them). The
    child's stderr (progress, warnings) goes to ours; a child that fails, or ends without
    a result, raises RuntimeError naming the call.
    """
    call = f"{module}.{function}{args!r}"
    code = (f"import json; from {module} import {function}; "
            f"print({RESULT_PREFIX!r} + json.dumps({function}(*{args!r})))")
    done = subprocess.run([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, check=False, env=env)
    if done.returncode != 0:
        raise RuntimeError(f"{call} failed in its process (exit status {done.returncode}; its error is printed above)")
    line = next((x for x in done.stdout.splitlines() if x.startswith(RESULT_PREFIX)), None)
    if line is None:
        raise RuntimeError(f"{call} ended without a result line in its process")
    return json.loads(line[len(RESULT_PREFIX):])

"""Calling a benchmark's function in a fresh Python interpreter: nothing compiled, traced or
cached in memory, so what it measures is what a new process of a user's pays."""

from __future__ import annotations

import json
import subprocess
import sys

RESULT_PREFIX = "RESULT "


def call_in_fresh_process(module: str, function: str, *args) -> dict:
    """``module.function(*args)`` in a new interpreter; its JSON-serialisable result.

    ``args`` are literals (str, int, float, bool, None, tuples and lists of them). The
    child's stderr (progress, warnings) goes to ours; a child that fails raises
    RuntimeError with its exit status.
    """
    code = (f"import json; from {module} import {function}; "
            f"print({RESULT_PREFIX!r} + json.dumps({function}(*{args!r})))")
    done = subprocess.run([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{module}.{function}{args!r} failed in its process (exit status {done.returncode}; "
                           "its error is printed above)")
    line = next(x for x in done.stdout.splitlines() if x.startswith(RESULT_PREFIX))
    return json.loads(line[len(RESULT_PREFIX):])

"""Importing seac_jax (and Brax through it) prints nothing but our own output."""

import subprocess
import sys


def test_import_prints_nothing():
    code = "import seac_jax, seac_jax.env, seac_jax.loop, brax.envs; print('done')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout == "done\n"
    assert "warp" not in out.stderr.lower(), out.stderr

"""Importing Brax without the lines its optional MuJoCo-Warp import prints.

Brax imports ``mujoco.mjx``, whose ``warp`` module prints "Failed to import warp: ..." and
"Failed to import mujoco_warp: ..." to stdout when NVIDIA Warp is absent (always, on CPU).
Importing that module once here with those lines held back leaves it in ``sys.modules``,
so Brax's later import prints nothing; any other line it printed is passed on.
"""

from __future__ import annotations

import contextlib
import io
import sys

_NOISE = ("Failed to import warp:", "Failed to import mujoco_warp:")


def import_mjx_quietly() -> None:
    """Import ``mujoco.mjx.warp`` (if MuJoCo is installed) without its warp-missing lines."""
    if "mujoco.mjx.warp" in sys.modules:
        return
    captured = io.StringIO()
    try:
        with contextlib.redirect_stdout(captured):
            import mujoco.mjx.warp  # noqa: F401
    except ImportError:
        pass  # no MuJoCo: Brax's envs that need it are not ours
    finally:
        kept = [line for line in captured.getvalue().splitlines() if not line.startswith(_NOISE)]
        if kept:
            print("\n".join(kept))

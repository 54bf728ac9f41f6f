"""Writing a run's files whole or not at all: the bytes go to a temporary file beside the
target, which is renamed over it once complete, so a full disk or a kill never leaves a
truncated ``policy.npz`` or ``final_eval.json`` (the previous file, if any, stays)."""

from __future__ import annotations

import contextlib
import os


class RunFileWriteError(OSError):
    """A run file could not be written; nothing partial is left."""

    def __init__(self, path: str, needed: int, cause: OSError):
        from seac_jax.footprint import disk_free, size

        self.path, self.needed, self.free = path, needed, disk_free(path)
        super().__init__(f"could not write {path} ({cause.strerror or cause}): it needs {size(needed)}, "
                         f"{size(self.free)} is free")


def write_bytes(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically; raise ``RunFileWriteError`` naming the path,
    the bytes it needed and the bytes free."""
    partial = f"{path}.partial-{os.getpid()}"
    try:
        with open(partial, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(partial, path)
    except OSError as err:
        with contextlib.suppress(OSError):
            os.remove(partial)
        raise RunFileWriteError(path, len(data), err) from err

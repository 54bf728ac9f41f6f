"""One run per run directory: a process claims the directory before it writes there.

The claim is an exclusive ``flock`` on ``RUN_DIR/.claim``, which holds who claimed it. The
kernel releases the lock of a process that dies however it dies (kill -9 included), so a
dead run never blocks the directory; the file it leaves says who it was, and the next run
names it when it takes over. A run that ends removes the file before it lets go. Claims
nest within one process (the CLI claims for the whole run, ``loop.train`` again inside).
``flock`` is advisory and local: it guards against runs on one machine (or one NFS client).
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import os
import socket
from collections.abc import Callable, Iterator

CLAIM_FILE = ".claim"

_held: dict[str, int] = {}  # run dir -> how many nested claims this process holds on it


class RunDirInUseError(RuntimeError):
    """Another live process holds the run directory's claim."""


def _holder(fd: int) -> str:
    os.lseek(fd, 0, os.SEEK_SET)
    return os.read(fd, 4096).decode(errors="replace").strip()


@contextlib.contextmanager
def claim(run_dir: str, report: Callable[[str], None] = print) -> Iterator[None]:
    """Hold ``run_dir`` for this process (creating it); raise ``RunDirInUseError`` naming the
    holder if another live process holds it, and ``report`` a claim taken over from a dead one."""
    path = os.path.abspath(run_dir)
    if path in _held:
        _held[path] += 1
        try:
            yield
        finally:
            _held[path] -= 1
        return
    os.makedirs(path, exist_ok=True)
    fd = _lock(os.path.join(path, CLAIM_FILE), run_dir)
    try:
        left = _holder(fd)
        if left:
            report(f"warning: {run_dir} was claimed by a run that did not end cleanly ({left}); taking it over")
        since = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()} since {since}\n".encode(), 0)
        _held[path] = 1
        try:
            yield
        finally:
            del _held[path]
            # Removed while still locked: a process that opened it meanwhile finds, once it
            # holds the lock, that the path names another file (or none) and tries again.
            os.unlink(os.path.join(path, CLAIM_FILE))
    finally:
        os.close(fd)  # releases the lock


def _lock(file: str, run_dir: str) -> int:
    """An fd of ``file`` holding its exclusive lock, the path still naming that file."""
    while True:
        fd = os.open(file, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd) or "a process that is starting"
            os.close(fd)
            raise RunDirInUseError(f"{run_dir} is in use by another run ({holder}); wait for it to end, "
                                   "or pick another --run-dir") from None
        try:
            if os.stat(file).st_ino == os.fstat(fd).st_ino:
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)

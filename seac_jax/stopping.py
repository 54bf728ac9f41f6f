"""How SIGINT and SIGTERM stop a run: at the next chunk boundary with a checkpoint saved
(``stop_requests``, used by the training loop), and, for the command line, within a
bounded time whatever the process is doing (``StopDeadline``).

A Python signal handler runs only between bytecodes of the main thread: while XLA
compiles or a chunk runs, the main thread is inside C++ and the handler waits, possibly
for minutes. The C-level handler still writes the signal's number to the wakeup fd at
once, so a thread reading that fd learns of the signal in time to end the process when
the loop cannot stop on its own. The library never ends its caller's process (a notebook
kernel must survive Ctrl-C); only the CLI arms the deadline.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_armed: list[StopDeadline] = []  # the CLI's deadline, while one is armed
GRACE_S = 25.0
"""After a first signal the CLI's process ends within this many seconds, saved or not."""
EXIT_STOPPED = 130
"""The exit status of a run stopped by SIGINT or SIGTERM."""


def _on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def stop_requests():
    """Yield a list that the first SIGINT/SIGTERM appends its number to, so the loop stops at
    its next chunk boundary (and saves a checkpoint); a second one interrupts at once
    (KeyboardInterrupt). Elsewhere than on the main thread no handler can be installed and
    the list stays empty."""
    requested: list[int] = []
    if not _on_main_thread():
        yield requested
        return

    def handler(signum, frame):
        if requested:
            raise KeyboardInterrupt
        requested.append(signum)
        if _armed:
            return  # the deadline's thread has said it already, when the signal came
        print(
            f"\n{signal.Signals(signum).name}: stopping after the current chunk to save a checkpoint "
            "(send it again to stop at once)",
            file=sys.stderr,
        )

    previous = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
    try:
        yield requested
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


class StopDeadline:
    """The CLI's guarantee: once SIGINT or SIGTERM arrives, the process ends within
    ``grace_s`` seconds (exit ``EXIT_STOPPED``) if the loop has not stopped it by then, and
    at once on a second signal. ``describe()`` says what is kept, for the last line printed."""

    def __init__(self, grace_s: float = GRACE_S, describe=lambda: ""):
        self.grace_s = grace_s
        self.describe = describe
        self._reader, self._writer = socket.socketpair()
        self._writer.setblocking(False)
        self._previous_fd = None
        self._previous_term = None
        self._received: list[int] = []
        self._closed = threading.Event()

    def __enter__(self) -> StopDeadline:
        if not _on_main_thread():
            return self
        self._previous_fd = signal.set_wakeup_fd(self._writer.fileno(), warn_on_full_buffer=False)
        # SIGTERM's default action kills without a word; a handler makes it reach the wakeup fd
        # and end the run as SIGINT does (loop.stop_requests replaces it during training).
        self._previous_term = signal.getsignal(signal.SIGTERM)
        if self._previous_term == signal.SIG_DFL:
            signal.signal(signal.SIGTERM, _interrupt)
        threading.Thread(target=self._watch, name="seac_jax-stop-deadline", daemon=True).start()
        _armed.append(self)
        return self

    def __exit__(self, *exc) -> None:
        self._closed.set()
        if self in _armed:
            _armed.remove(self)
        if self._previous_fd is not None:
            signal.set_wakeup_fd(self._previous_fd)
            signal.signal(signal.SIGTERM, self._previous_term)
        with contextlib.suppress(OSError):
            self._writer.send(b"\0")  # wakes the watch thread so it ends

    def _watch(self) -> None:
        while not self._closed.is_set():
            try:
                data = self._reader.recv(16)
            except OSError:
                return
            for signum in data:
                if self._closed.is_set() or signum not in STOP_SIGNALS:
                    continue
                self._received.append(signum)
                name = signal.Signals(signum).name
                if len(self._received) == 1:
                    print(f"\n{name}: stopping at the next chunk boundary with a checkpoint, or within "
                          f"{self.grace_s:g} s without one (send it again to stop at once)", file=sys.stderr, flush=True)
                    timer = threading.Timer(self.grace_s, self._end, args=(f"{name}: still running {self.grace_s:g} s later",))
                    timer.daemon = True
                    timer.start()
                else:
                    self._end(f"{name} again")

    def _end(self, why: str) -> None:
        if self._closed.is_set():
            return
        kept = self.describe()
        print(f"\n{why}: ending now (exit {EXIT_STOPPED})" + (f"; {kept}" if kept else ""), file=sys.stderr, flush=True)
        os._exit(EXIT_STOPPED)


def _interrupt(signum, frame):
    raise KeyboardInterrupt

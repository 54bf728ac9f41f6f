"""How a process of a multi-process run ends when a peer goes silent
(``seac_jax.distributed.PeerWatch``), against a key-value store in memory: each case runs in
a subprocess, since the watch ends its process with ``os._exit``."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from seac_jax.distributed import EXIT_PEER_LOST

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TIMEOUT_S = 3  # seconds: a loaded machine can starve a thread for more than one

# A store like the coordination service's, with process 1 run by a thread of this process:
# it beats while `PEER` says "alive", stops for "silent", says it is done for "done".
_SCRIPT = """
import sys, threading, time
from seac_jax.distributed import Cluster, KEY_PREFIX, PeerWatch

class Store:
    def __init__(self, broken=False):
        self.values, self.lock, self.broken = {}, threading.Lock(), broken
    def key_value_set(self, key, value, allow_overwrite=False):
        with self.lock:
            self.values[key] = value
    def key_value_increment(self, key, by):
        if self.broken:
            raise RuntimeError("UNAVAILABLE: failed to connect to all addresses")
        with self.lock:
            self.values[key] = str(int(self.values.get(key, "0")) + by)
    def key_value_try_get(self, key):
        with self.lock:
            if key not in self.values:
                raise RuntimeError(f"NOT_FOUND: {key}")
            return self.values[key]

PEER, FAIL, BROKEN, TIMEOUT = sys.argv[1], sys.argv[2] == "fail", sys.argv[3] == "broken", int(sys.argv[4])
store = Store(BROKEN)
def peer():
    if PEER == "done":
        store.key_value_set(f"{KEY_PREFIX}/done/1", "1")
    while PEER == "alive":
        store.key_value_increment(f"{KEY_PREFIX}/beat/1", 1)
        time.sleep(0.05)
threading.Thread(target=peer, daemon=True).start()
print(f"watching from {time.monotonic()}", flush=True)  # the bound counts from here, not the imports
watch = PeerWatch(Cluster("127.0.0.1:1", 2, 0, TIMEOUT), client=store).start()
if FAIL:
    try:
        raise RuntimeError("Gloo all-reduce failed: Connection reset by peer")
    except RuntimeError:
        watch.failed()
time.sleep(TIMEOUT + 2)  # longer than the timeout, with room for the watch to act
watch.finish()
print("finished")
"""


def _run(peer: str, fail: bool = False, broken: bool = False) -> tuple[int, str, float]:
    """The exit status, the output, and the seconds from the watch's start to the end
    (CLOCK_MONOTONIC is one clock for every process; a loaded machine's slow imports do
    not count)."""
    argv = [peer, "fail" if fail else "-", "broken" if broken else "-", str(TIMEOUT_S)]
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, *argv],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    end = time.monotonic()
    started = [float(line.split()[-1]) for line in proc.stdout.splitlines() if line.startswith("watching from ")]
    assert started, proc.stderr[-2000:]
    return proc.returncode, proc.stderr + proc.stdout, end - started[0]


def test_a_silent_peer_ends_the_process_with_its_name_in_bounded_time():
    code, out, took = _run("silent")
    assert code == EXIT_PEER_LOST, out
    assert f"error: process 1 of 2 sent no heartbeat for {TIMEOUT_S} s" in out and "--resume" in out
    assert "finished" not in out and took < TIMEOUT_S + 2 + 10


def test_a_live_or_finished_peer_is_left_alone():
    for peer in ("alive", "done"):
        code, out, _ = _run(peer)
        assert code == 0 and "finished" in out and "error" not in out, (peer, out)


@pytest.mark.parametrize("peer, code, needle", [
    # A collective failed because the peer died: the heartbeats name it, no traceback.
    ("silent", EXIT_PEER_LOST, "process 1 of 2 sent no heartbeat"),
    # This process's own error, its peers alive: the traceback, status 1.
    ("alive", 1, "RuntimeError: Gloo all-reduce failed"),
])
def test_an_error_in_the_run_ends_it_with_the_peer_named_or_its_traceback(peer, code, needle):
    got, out, took = _run(peer, fail=True)
    assert got == code and needle in out, out
    assert ("Traceback" in out) == (code == 1), out
    assert took < TIMEOUT_S + 10


def test_an_unreachable_coordinator_ends_the_process_naming_it():
    code, out, _ = _run("alive", broken=True)
    assert code == EXIT_PEER_LOST, out
    assert "lost the coordinator at 127.0.0.1:1 (process 0): RuntimeError: UNAVAILABLE" in out

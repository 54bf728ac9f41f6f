"""One run over several processes (hosts), through JAX's own runtime (``jax.distributed``).

Every process runs the same program on its own devices; the devices of all processes form
one mesh (``seac_jax.data_parallel``), and XLA's collectives (gloo on CPU, NCCL on GPU)
carry the gradient sums between them. Process 0 writes the logs, policies and results;
every process takes part in each checkpoint (the state is gathered, so any process, or
a later run with another layout, can restore it). A process that dies is noticed by the
coordination service within ``heartbeat_timeout_s``, and the others end with a message
naming the lost process instead of waiting forever inside a collective.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import sys
import threading
import time
import traceback
from typing import NoReturn

import jax

COORDINATOR_ENV = "JAX_COORDINATOR_ADDRESS"
"""JAX's own variables, read when the flags are not given (as ``jax.distributed.initialize`` does)."""
NUM_PROCESSES_ENV = "JAX_NUM_PROCESSES"
PROCESS_ID_ENV = "JAX_PROCESS_ID"
DEFAULT_HEARTBEAT_TIMEOUT_S = 30
EXIT_PEER_LOST = 3
"""The exit status of a process whose run lost another process."""
KEY_PREFIX = "seac_jax"


@dataclasses.dataclass(frozen=True)
class Cluster:
    """Where this process stands in a multi-process run."""

    coordinator: str | None = None
    """HOST:PORT of process 0's coordination service (None: one process)."""
    num_processes: int = 1
    """How many processes take part."""
    process_id: int = 0
    """This process's rank, 0 .. num_processes - 1."""
    heartbeat_timeout_s: int = DEFAULT_HEARTBEAT_TIMEOUT_S
    """Seconds without a heartbeat after which a process counts as dead and the run ends."""

    @classmethod
    def from_flags(cls, coordinator: str | None, num_processes: int | None, process_id: int | None,
                   heartbeat_timeout_s: int = DEFAULT_HEARTBEAT_TIMEOUT_S) -> Cluster:
        """The cluster of the flags, else of JAX's environment variables, else one process."""
        coordinator = coordinator or os.environ.get(COORDINATOR_ENV) or None
        num = num_processes if num_processes is not None else _int_env(NUM_PROCESSES_ENV, 1)
        pid = process_id if process_id is not None else _int_env(PROCESS_ID_ENV, 0)
        cluster = cls(coordinator, num, pid, heartbeat_timeout_s)
        cluster.check()
        return cluster

    @property
    def several(self) -> bool:
        """Whether more than one process takes part."""
        return self.num_processes > 1

    def check(self) -> None:
        """Raise ValueError naming a bad value."""
        if self.num_processes < 1:
            raise ValueError(f"num_processes={self.num_processes} must be >= 1")
        if not 0 <= self.process_id < self.num_processes:
            raise ValueError(f"process_id={self.process_id} must be in [0, {self.num_processes - 1}]")
        if self.several and not self.coordinator:
            raise ValueError(f"num_processes={self.num_processes} needs --coordinator HOST:PORT "
                             f"(or {COORDINATOR_ENV}), the address of process 0")
        if self.coordinator is not None:
            host, _, port = self.coordinator.rpartition(":")
            if not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f"coordinator={self.coordinator!r} must be HOST:PORT (e.g. 10.0.0.1:1234)")
        if self.heartbeat_timeout_s < 1:
            raise ValueError(f"heartbeat_timeout_s={self.heartbeat_timeout_s} must be >= 1")


def _int_env(name: str, default: int) -> int:
    value = os.environ.get(name)
    if value is None or value == "":
        return default
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"{name}={value!r} must be an integer") from None


def start(cluster: Cluster, cpu_devices: int | None = None) -> PeerWatch | None:
    """Join the run (before JAX computes anything): CPU collectives over gloo, this
    process's ``cpu_devices`` CPU devices, ``jax.distributed.initialize``; returns the
    watch on the other processes (None for one process), which finishes at exit."""
    if cpu_devices is not None:
        try:
            jax.config.update("jax_num_cpu_devices", int(cpu_devices))
        except RuntimeError:
            pass  # the backend already started (a caller in this process computed): keep its devices
    if not cluster.several:
        return None
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(
        coordinator_address=cluster.coordinator,
        num_processes=cluster.num_processes,
        process_id=cluster.process_id,
        # The runtime's own watch is the fallback: PeerWatch ends a process first, with a message.
        heartbeat_timeout_seconds=2 * cluster.heartbeat_timeout_s + 10,
        initialization_timeout=max(60, 4 * cluster.heartbeat_timeout_s),
    )
    watch = PeerWatch(cluster).start()
    # Before JAX's own shutdown (atexit runs last-registered first): once process 0 has passed
    # the shutdown barrier its coordination service is gone, and a watch still polling it in
    # another process would take that for a lost coordinator and end a run that succeeded.
    atexit.register(watch.finish)
    return watch


def _client():
    from jax._src import distributed as jax_distributed  # the runtime's own client (no public handle)

    return jax_distributed.global_state.client


class PeerWatch:
    """A thread that ends this process, with a message naming the lost process, once a peer
    has sent no heartbeat for ``timeout_s`` (or the coordinator cannot be reached).

    Each process bumps its own counter in the coordination service's key-value store every
    ``timeout_s / 10`` and watches the others' counters change, by its own clock (hosts'
    clocks may differ). JAX's runtime notices a dead peer too, but ends the process with an
    abort and a C++ stack trace; its own timeout is set longer, so this one speaks first.
    """

    def __init__(self, cluster: Cluster, client=None):
        self.cluster = cluster
        self.client = client if client is not None else _client()
        self.interval = max(0.2, cluster.heartbeat_timeout_s / 10)
        self.finished = threading.Event()
        self.thread = threading.Thread(target=self._run, name="seac_jax-peer-watch", daemon=True)

    def start(self) -> PeerWatch:
        """Begin sending and watching heartbeats."""
        self.thread.start()
        return self

    def finish(self) -> None:
        """Say this process ended on purpose (its silence from now on is no failure)."""
        try:
            self.client.key_value_set(f"{KEY_PREFIX}/done/{self.cluster.process_id}", "1", allow_overwrite=True)
        except Exception:
            pass
        self.finished.set()

    def failed(self) -> NoReturn:
        """End this process after an exception in the run (call from its ``except``): exit 3
        naming the peer if one was lost, else exit 1 with the traceback.

        A collective fails at once when a peer dies, long before its heartbeats stop, so the
        heartbeats get their full timeout to name it. The exit skips JAX's shutdown barrier,
        which would wait on peers held in a collective and then abort this process."""
        time.sleep(self.cluster.heartbeat_timeout_s + 3 * self.interval)  # the watch thread may end the process meanwhile
        traceback.print_exc()
        sys.stderr.flush()
        os._exit(1)

    def _lost(self, message: str) -> None:
        print(f"error: {message}; ending this process (exit {EXIT_PEER_LOST}). Start every process again "
              "with --resume to continue from the last checkpoint.", file=sys.stderr, flush=True)
        os._exit(EXIT_PEER_LOST)

    def _run(self) -> None:
        me = self.cluster.process_id
        peers = [p for p in range(self.cluster.num_processes) if p != me]
        seen = {p: (None, time.monotonic()) for p in peers}
        while not self.finished.wait(self.interval):
            try:
                self.client.key_value_increment(f"{KEY_PREFIX}/beat/{me}", 1)
                for p in peers:
                    if _try_get(self.client, f"{KEY_PREFIX}/done/{p}") is not None:
                        continue
                    count = _try_get(self.client, f"{KEY_PREFIX}/beat/{p}")
                    last, since = seen[p]
                    if count != last:
                        seen[p] = (count, time.monotonic())
                    elif time.monotonic() - since > self.cluster.heartbeat_timeout_s:
                        self._lost(f"process {p} of {self.cluster.num_processes} sent no heartbeat for "
                                   f"{self.cluster.heartbeat_timeout_s} s (killed, crashed or unreachable)")
            except Exception as err:  # the coordination service (process 0) is gone
                if self.finished.is_set():
                    return
                self._lost(f"lost the coordinator at {self.cluster.coordinator} (process 0): "
                           f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}")


def _try_get(client, key: str) -> str | None:
    """The value under ``key``, None while there is none."""
    try:
        return client.key_value_try_get(key)
    except Exception as err:
        if "NOT_FOUND" in str(err) or "not found" in str(err).lower():
            return None
        raise


def is_primary() -> bool:
    """Whether this process writes the run's files (process 0, or the only one)."""
    return jax.process_index() == 0

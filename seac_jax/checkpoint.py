"""Checkpoints of a whole training run, with orbax-checkpoint's ``CheckpointManager``.

A checkpoint is one orbax step directory (the step is the env-step count) holding

- ``state``: the train state pytree (every parameter, optimizer state, target network,
  log alpha, the replay buffer's contents and position, observation statistics, the env
  states, every RNG key, the counters) and the evaluation key, as stored by
  ``StandardSave``; typed PRNG keys are stored as their ``uint32`` key data;
- ``meta``: JSON with the config, the loop position, the metrics logged so far, the
  layout of every leaf (path, shape, dtype) and a BLAKE2b digest of every stored byte.

orbax writes each step into a temporary directory and renames it when complete, so a save
that is killed never replaces a good checkpoint; the digest catches what a rename cannot
(a file truncated or overwritten later). ``RunCheckpointer.restore_latest`` walks back from
the newest step to the first one that restores and verifies, naming each bad one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import logging
import os
import re
import shutil
import sys
import threading
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from seac_jax.data_parallel import host_value, is_key

FORMAT = "seac_jax.checkpoint/1"
# The name orbax's AsyncCheckpointer gives the plain threading.Thread it writes a step in.
ORBAX_WRITER_THREAD = "async_save"


class IncompatibleCheckpointError(ValueError):
    """The checkpoint's state has other leaves, shapes or dtypes than the config asks for."""


class CorruptCheckpointError(RuntimeError):
    """A checkpoint that cannot be restored or whose bytes do not match its digest."""


class CheckpointWriteError(OSError):
    """A checkpoint could not be written (no space, no permission, the dir removed); its
    partial files are gone and the checkpoints saved before it are untouched."""

    def __init__(self, step: int, path: str, needed: int, cause: BaseException):
        from seac_jax.footprint import disk_free, size

        self.step, self.path, self.needed, self.free = step, path, needed, disk_free(path)
        reason = re.sub(r"^\[Errno \d+\] ", "", str(cause).split(" [os_error_code")[0].rsplit(": ", 1)[-1])
        reason = reason or type(cause).__name__
        super().__init__(f"could not write the checkpoint {path} ({reason}): it needs {size(needed)}, "
                         f"{size(self.free)} is free")


class _DropOrbaxErrors(logging.Filter):
    """orbax logs a failed background write with its traceback from several threads; the
    failure reaches the run once, as a ``CheckpointWriteError``."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not ("orbax" in record.pathname and record.levelno >= logging.ERROR)


class _DropOrbaxTaskErrors(logging.Filter):
    """The same failure again, when the garbage collector meets orbax's write tasks and
    futures whose exception nobody retrieved (asyncio logs each, tasks with a traceback)."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        unretrieved = message.startswith(("Task exception was never retrieved", "Future exception was never retrieved"))
        return not (unretrieved and "orbax" in message)


logging.getLogger("absl").addFilter(_DropOrbaxErrors())
logging.getLogger("asyncio").addFilter(_DropOrbaxTaskErrors())
_previous_unraisable_hook = sys.unraisablehook


def _drop_closed_loop_callbacks(unraisable) -> None:
    """After a failed write, tensorstore's futures still call back into orbax's closed event
    loop, and Python would print each refusal with a traceback: drop exactly those."""
    err = unraisable.exc_value
    if isinstance(err, RuntimeError) and str(err) == "Event loop is closed":
        return
    _previous_unraisable_hook(unraisable)


sys.unraisablehook = _drop_closed_loop_callbacks


def to_host(tree: Any) -> Any:
    """Host copies of every leaf, typed PRNG keys replaced by their uint32 key data.

    The copies are owned by the caller, so the device buffers may be donated while an
    asynchronous save is still writing them. Arrays split over several processes' devices
    are gathered, so every process holds (and a checkpoint stores) the whole state,
    whatever the layout it was trained in.
    """
    return jax.tree.map(lambda x: np.array(host_value(jax.random.key_data(x) if is_key(x) else x), copy=True), tree)


def from_host(tree: Any, template: Any) -> Any:
    """Device arrays shaped like ``template``; key-data leaves wrapped back into typed keys."""

    def restore(stored, like):
        if is_key(like):
            # The default implementation is the one every key of a run is made with; a
            # template of another one is refused rather than silently reinterpreted.
            key = jax.random.wrap_key_data(stored)
            if key.dtype != like.dtype:
                raise TypeError(f"key of type {like.dtype} cannot be restored (only {key.dtype})")
            return key
        return jax.numpy.asarray(stored, dtype=like.dtype)

    return jax.tree.map(restore, tree, template)


def storage_template(template: Any) -> Any:
    """The abstract stored form of a (possibly abstract) state: keys become key data."""

    def abstract(x):
        if is_key(x):
            return jax.eval_shape(jax.random.key_data, x)
        return jax.ShapeDtypeStruct(x.shape, x.dtype)

    return jax.tree.map(abstract, template)


def layout(tree: Any) -> list[list]:
    """[path, shape, dtype] of every leaf of a stored (host or abstract) tree."""
    flat, _ = jax.tree_util.tree_flatten_with_path(tree)
    return [[jax.tree_util.keystr(p), list(x.shape), str(np.dtype(x.dtype))] for p, x in flat]


def digest(host_tree: Any) -> str:
    """BLAKE2b of every leaf's path, shape, dtype and bytes, in tree order."""
    h = hashlib.blake2b(digest_size=32)
    flat, _ = jax.tree_util.tree_flatten_with_path(host_tree)
    for path, x in flat:
        x = np.ascontiguousarray(x)
        h.update(f"{jax.tree_util.keystr(path)}|{x.shape}|{x.dtype}|".encode())
        h.update(x.reshape(-1).view(np.uint8))
    return h.hexdigest()


def layout_difference(stored: list[list], wanted: list[list], limit: int = 5) -> list[str]:
    """Human-readable lines for the leaves whose path, shape or dtype differ."""
    lines = []
    stored_by_path = {p: (s, d) for p, s, d in stored}
    wanted_by_path = {p: (s, d) for p, s, d in wanted}
    for path in sorted(set(stored_by_path) | set(wanted_by_path)):
        a, b = stored_by_path.get(path), wanted_by_path.get(path)
        if a != b:
            show = lambda v: "absent" if v is None else f"{v[1]}{tuple(v[0])}"  # noqa: E731
            lines.append(f"{path}: checkpoint {show(a)}, config {show(b)}")
    if len(lines) > limit:
        lines = lines[:limit] + [f"... and {len(lines) - limit} more"]
    return lines


def saved_steps(directory: str) -> list[int]:
    """Steps of the finished checkpoints in ``directory``, oldest first, from its listing
    alone (orbax renames a step's directory to its number once written; safe from any thread)."""
    if not os.path.isdir(directory):
        return []
    return sorted(int(name) for name in os.listdir(directory) if name.isdigit())


@dataclasses.dataclass
class Restored:
    """A verified checkpoint: the payload with typed keys restored, and its metadata."""

    step: int
    payload: Any
    meta: dict
    path: str


class RunCheckpointer:
    """Saves and restores one run's checkpoints in ``directory`` (keeps the newest ``keep``)."""

    def __init__(self, directory: str, keep: int = 3, asynchronous: bool = True):
        if not isinstance(keep, int) or keep < 1:
            raise ValueError(f"keep={keep!r} must be a positive integer")
        self.directory = os.path.abspath(directory)
        # orbax's background writer synchronises the processes of a multi-process run while
        # the next chunk's collectives run: their order differs between processes and they
        # deadlock, so there the save finishes before training goes on.
        asynchronous = asynchronous and jax.process_count() == 1
        options = ocp.CheckpointManagerOptions(
            max_to_keep=keep, enable_async_checkpointing=asynchronous, create=True
        )
        self._manager = ocp.CheckpointManager(self.directory, options=options)
        self._pending: tuple[int, int] | None = None  # (step, bytes) of the save being written
        self._failed = False  # whether a save of this run failed (its leftovers are removed at close)

    def steps(self) -> list[int]:
        """Steps of the finalized checkpoints, oldest first (interrupted saves are not listed)."""
        self._manager.reload()
        return sorted(self._manager.all_steps())

    def step_path(self, step: int) -> str:
        """Directory of one step's checkpoint."""
        return os.path.join(self.directory, str(step))

    def save(self, step: int, payload: Any, meta: dict) -> None:
        """Start saving ``payload`` (any pytree of arrays) and ``meta`` (JSON) as ``step``.

        The arrays are copied to host memory before this returns; the write itself runs in
        the background until the next save, ``wait`` or ``close``.
        """
        host = to_host(payload)
        meta = dict(meta, format=FORMAT, step=int(step), layout=layout(host), digest=digest(host))
        needed = sum(x.nbytes for x in jax.tree.leaves(host))
        previous = self._finish_pending()
        try:
            self._manager.save(
                int(step),
                args=ocp.args.Composite(state=ocp.args.StandardSave(host), meta=ocp.args.JsonSave(meta)),
                force=True,
            )
        except Exception as err:
            self._discard_partial()
            raise CheckpointWriteError(int(step), self.step_path(step), needed, err) from err
        self._pending = (int(step), needed)
        if previous is not None:
            raise previous  # the last save failed in the background; this one is under way

    def _finish_pending(self) -> CheckpointWriteError | None:
        """Wait for the background write; its failure (partial files removed), if it failed."""
        pending, self._pending = self._pending, None
        try:
            self._manager.wait_until_finished()
        except Exception as err:
            self._discard_partial()
            step, needed = pending if pending is not None else (-1, 0)
            error = CheckpointWriteError(step, self.step_path(step), needed, err)
            error.__cause__ = err
            return error
        return None

    def _discard_partial(self) -> None:
        """Remove what failed saves left (orbax's temporary step directories), once the
        save's other background threads, which go on after the first one failed, are done."""
        self._failed = True
        for thread in threading.enumerate():
            # Orbax's own thread classes, and the plain thread its async checkpointer writes in.
            ours = type(thread).__module__.startswith("orbax") or thread.name == ORBAX_WRITER_THREAD
            if thread is not threading.current_thread() and ours:
                with contextlib.suppress(Exception):  # orbax's threads re-raise their failure on join
                    thread.join(timeout=60)
        if os.path.isdir(self.directory):
            for name in os.listdir(self.directory):
                if not name.isdigit():
                    shutil.rmtree(os.path.join(self.directory, name), ignore_errors=True)

    def read_meta(self, step: int) -> dict:
        """The JSON metadata of one step (no arrays are read)."""
        restored = self._manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))
        return restored.meta

    def restore(self, step: int, template: Any) -> Restored:
        """Restore one step into the shapes of ``template``; raise if it is incompatible or corrupt."""
        path = self.step_path(step)
        wanted = storage_template(template)
        try:
            meta = self.read_meta(step)
        except Exception as err:  # orbax raises many types for unreadable files
            raise CorruptCheckpointError(f"{path}: metadata unreadable ({type(err).__name__}: {err})") from err
        if meta.get("format") != FORMAT:
            raise CorruptCheckpointError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
        difference = layout_difference(meta["layout"], layout(wanted))
        if difference:
            raise IncompatibleCheckpointError(
                f"{path} holds a state of another shape:\n  " + "\n  ".join(difference)
            )
        try:
            restored = self._manager.restore(
                step, args=ocp.args.Composite(state=ocp.args.StandardRestore(wanted))
            )
        except Exception as err:
            raise CorruptCheckpointError(f"{path}: arrays unreadable ({type(err).__name__}: {err})") from err
        host = jax.tree.map(np.asarray, restored.state)
        if digest(host) != meta["digest"]:
            raise CorruptCheckpointError(f"{path}: stored bytes do not match the checkpoint's digest")
        return Restored(step=step, payload=from_host(host, template), meta=meta, path=path)

    def restore_latest(self, template: Any, report: Callable[[str], None] = print) -> Restored | None:
        """The newest checkpoint that restores and verifies; ``None`` if there is none.

        Corrupt steps are reported (by path) and skipped; an incompatible one raises
        ``IncompatibleCheckpointError`` at once (an older step would not fit either).
        """
        for step in reversed(self.steps()):
            try:
                return self.restore(step, template)
            except CorruptCheckpointError as err:
                report(f"warning: corrupt checkpoint skipped: {err}")
        return None

    def wait(self) -> None:
        """Block until the background write of the last save has finished; raise
        ``CheckpointWriteError`` if it failed."""
        failed = self._finish_pending()
        if failed is not None:
            raise failed

    def close(self) -> None:
        """Finish pending writes and release the manager; raise ``CheckpointWriteError`` if
        the last write failed."""
        failed = self._finish_pending()
        try:
            self._manager.close()
        except Exception as err:  # a failed save's last background thread
            failed = failed or CheckpointWriteError(-1, self.directory, 0, err)
        if self._failed or failed is not None:
            self._discard_partial()  # what background threads of a failed save wrote after it failed
        if failed is not None:
            raise failed

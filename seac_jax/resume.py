"""Finding a run's checkpoint again: the newest good one, refused when the config asks for
another algorithm or other shapes, and ``load_checkpoint`` for analysis or export."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

from seac_jax.checkpoint import IncompatibleCheckpointError, RunCheckpointer
from seac_jax.configs import Config
from seac_jax.programs import state_shape
from seac_jax.run_dir import CHECKPOINT_DIR, config_changes, load_run_config


def restore_compatible(config: Config, seeds: int | Sequence[int], checkpointer: RunCheckpointer,
                       report: Callable[[str], None], members: dict | None = None):
    """The newest good checkpoint (None if there is none), refused (IncompatibleCheckpointError)
    if it holds another algorithm, another state shape than ``config``, or other seeds or
    sweep settings (``members``: ``Members.to_json()`` of a vmapped run)."""
    steps = checkpointer.steps()
    if not steps:
        return None
    try:
        stored = checkpointer.read_meta(steps[-1])["config"]
    except Exception:  # a corrupt newest step: restore_latest reports it and goes back
        stored = None
    if stored is not None and stored.get("algo") != config.algo:
        raise IncompatibleCheckpointError(
            f"the checkpoint holds a {stored.get('algo')} run, not {config.algo}; "
            "resume it with its own algorithm or train in another run dir"
        )
    try:
        restored = checkpointer.restore_latest(state_shape(config, seeds), report=report)
    except IncompatibleCheckpointError as err:
        changes = config_changes(stored, config) if stored is not None else []
        raise IncompatibleCheckpointError(
            f"{err}\nthe config changes the state's shapes"
            + (": " + "; ".join(changes) if changes else "")
            + "\nresume with the run's own values or train in another run dir"
        ) from None
    if restored is not None and restored.meta.get("members") != members:
        raise IncompatibleCheckpointError(
            f"the checkpoint's seeds and sweep are {restored.meta.get('members')}, not {members}; "
            "resume with the run's own --seeds/--sweep or train in another run dir"
        )
    if restored is not None:
        changes = config_changes(restored.meta["config"], config)
        if changes:
            report(
                "note: resuming with changed fields (" + "; ".join(changes) + "); the run will not be "
                "identical to one that was never interrupted"
            )
    return restored


def load_checkpoint(run_dir: str, config: Config | None = None, report: Callable[[str], None] = print):
    """The newest good checkpoint of a run dir: (config, train state, checkpoint metadata).

    Raises FileNotFoundError when the run dir has no good checkpoint.
    """
    if config is None:
        config = load_run_config(run_dir)
    checkpointer = RunCheckpointer(os.path.join(run_dir, CHECKPOINT_DIR))
    try:
        seeds = config.seed
        for step in reversed(checkpointer.steps()):  # a corrupt step's metadata may not read
            try:
                seeds = checkpointer.read_meta(step).get("seeds", config.seed)
                break
            except Exception:
                continue
        restored = checkpointer.restore_latest(state_shape(config, seeds), report=report)
    finally:
        checkpointer.close()
    if restored is None:
        raise FileNotFoundError(f"no good checkpoint in {os.path.join(run_dir, CHECKPOINT_DIR)}")
    return config, restored.payload["train_state"], restored.meta

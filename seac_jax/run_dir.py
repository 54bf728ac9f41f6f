"""A run directory: what a run writes there, how to tell one holds a run, and its config."""

from __future__ import annotations

import json
import os
import shutil

from seac_jax.configs import Config, config_from_json

CHECKPOINT_DIR = "checkpoints"
METRICS_FILE = "metrics.jsonl"
"""One JSON line per evaluation (per member and evaluation for a run of several)."""
MEMBERS_FILE = "members.json"
"""The seeds and sweep of a run of several members (``Members.to_json()``)."""
RESULTS_FILE = "results.csv"
"""A run of several members' final results, one row per member."""
POLICIES_DIR = "policies"
"""A run of several members' exported policies, one file per member."""
TENSORBOARD_DIR = "tensorboard"
# What a run writes into its dir (removed by overwrite; their presence means "a run is here").
RUN_FILES = ("config.json", MEMBERS_FILE, METRICS_FILE, "final_eval.json", "policy.npz", RESULTS_FILE)
RUN_DIRS = (CHECKPOINT_DIR, POLICIES_DIR, TENSORBOARD_DIR)


def default_run_dir(algo: str, seed: int, members: dict | None = None) -> str:
    """Where a run goes when no directory is named: runs/<algo>-<seed>, or for several
    members (``Members.to_json()``) runs/<algo>-s<first>-<last>[-<swept fields>]."""
    if not members:
        return os.path.join("runs", f"{algo}-{seed}")
    seeds = members["seeds"]
    contiguous = seeds == list(range(seeds[0], seeds[0] + len(seeds)))
    name = f"{algo}-s{seeds[0]}-{seeds[-1]}" if contiguous else f"{algo}-s" + "_".join(map(str, seeds))
    return os.path.join("runs", "-".join([name, *members["sweep"]]))


def holds_run(run_dir: str) -> bool:
    """Whether a directory already holds (part of) a training run."""
    return any(os.path.exists(os.path.join(run_dir, name)) for name in RUN_FILES + RUN_DIRS)


def clear_run(run_dir: str) -> None:
    """Remove what a run wrote into its dir (and nothing else)."""
    for name in RUN_FILES:
        path = os.path.join(run_dir, name)
        if os.path.exists(path):
            os.remove(path)
    for name in RUN_DIRS:
        shutil.rmtree(os.path.join(run_dir, name), ignore_errors=True)


def read_run_config(run_dir: str) -> dict:
    """The config.json of a run dir, as a dict."""
    with open(os.path.join(run_dir, "config.json")) as f:
        return json.load(f)


def load_run_config(run_dir: str) -> Config:
    """The config a run dir was trained with."""
    return config_from_json(read_run_config(run_dir))


def write_run_config(run_dir: str, config: Config) -> None:
    """Write config.json (creating the dir)."""
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, "config.json"), "w") as f:
        json.dump(config.to_json(), f, indent=2)


def json_config(config: Config) -> dict:
    """The config as it reads back from JSON (tuples become lists)."""
    return json.loads(json.dumps(config.to_json()))


def config_changes(stored: dict, config: Config) -> list[str]:
    """'field: old -> new' for every field that differs from a stored config."""
    new = json_config(config)
    return [f"{k}: {stored.get(k)!r} -> {new[k]!r}" for k in new if stored.get(k) != new[k]]


def write_members(run_dir: str, members: dict | None) -> None:
    """Write members.json for a run of several members (a plain run writes none)."""
    if members is not None:
        os.makedirs(run_dir, exist_ok=True)
        with open(os.path.join(run_dir, MEMBERS_FILE), "w") as f:
            json.dump(members, f, indent=2)


def read_members(run_dir: str) -> dict | None:
    """The members.json of a run dir, or None for a plain run."""
    path = os.path.join(run_dir, MEMBERS_FILE)
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)

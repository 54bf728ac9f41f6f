"""Training on N devices against one: run as ``python -m tests.data_parallel_check N OUT.json``
in a process with N CPU devices (``XLA_FLAGS=--xla_force_host_platform_device_count=N``);
``tests/test_data_parallel.py`` reads the JSON it writes.

For each case, the largest difference between the two final train states, relative to the
largest magnitude of that leaf (float leaves; integer leaves and keys must be equal).
"""

from __future__ import annotations

import json
import sys

import jax
import numpy as np

from seac_jax.checkpoint import to_host
from seac_jax.loop import train
from seac_jax.resume import load_checkpoint
from tests.tiny import tiny_config


def difference(a, b) -> dict:
    """Worst relative difference of float leaves, and whether every other leaf is equal."""
    worst, path_of_worst, exact = 0.0, None, True
    flat_a, _ = jax.tree_util.tree_flatten_with_path(to_host(a))
    for (path, x), y in zip(flat_a, jax.tree.leaves(to_host(b)), strict=True):
        if x.dtype.kind == "f":
            scale = max(float(np.max(np.abs(x))), 1e-12) if x.size else 1.0
            d = float(np.max(np.abs(x - y))) / scale if x.size else 0.0
            if d > worst:
                worst, path_of_worst = d, jax.tree_util.keystr(path)
        else:
            exact &= bool(np.array_equal(x, y))
    return {"relative": worst, "leaf": path_of_worst, "others_equal": exact}


def split_over(state, devices: int) -> bool:
    """Whether the env states and the replay rows live on every device, a share each."""
    leaves = jax.tree.leaves(state.env_state) + (jax.tree.leaves(state.replay.data) if hasattr(state, "replay") else [])
    return all(len(x.sharding.device_set) == devices and not x.sharding.is_fully_replicated for x in leaves)


def main(devices: int, out: str, run_dir: str) -> None:
    assert len(jax.devices()) == devices, jax.devices()
    results = {}
    for algo in ("seac", "eppo"):
        config = tiny_config(algo)
        one, history_one = train(config, devices=1)
        # SEAC's run on the mesh also writes the checkpoint that is restored below.
        many, history_many = train(config, devices=devices, run_dir=run_dir if algo == "seac" else None)
        if algo == "seac":
            saved = many
        results[algo] = difference(one, many) | {
            "split": split_over(many, devices),
            "params_replicated": all(x.sharding.is_fully_replicated for x in jax.tree.leaves(many.actor_params)),
            "eval_success": [history_one[-1]["eval"]["success_rate"], history_many[-1]["eval"]["success_rate"]],
        }
    config = tiny_config("seac")
    seeds = list(range(devices))
    stacked, _ = train(config, seeds=seeds, devices=1)
    by_member, _ = train(config, seeds=seeds, devices=devices)
    results["members_over_devices"] = difference(stacked, by_member) | {
        "member_per_device": all(len(x.sharding.device_set) == devices for x in jax.tree.leaves(by_member.actor_params))}
    # A checkpoint holds the whole state whatever the layout: restored in this process
    # without a mesh it is the N-device run's final state, byte for byte.
    _, restored, _ = load_checkpoint(run_dir, report=lambda _: None)
    results["checkpoint"] = difference(saved, restored)
    with open(out, "w") as f:
        json.dump(results, f, indent=2)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2], sys.argv[3])

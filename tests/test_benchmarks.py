"""The benchmark scripts run and write complete, finite JSON (tiny settings)."""

from __future__ import annotations

import json
import math

import pytest

from benchmarks import env_throughput, train_throughput

# Each test trains or benchmarks for ~40 s; CI runs them in the slow pass.
pytestmark = pytest.mark.slow


def test_env_throughput_writes_rows(tmp_path):
    out = tmp_path / "env.json"
    env_throughput.main(["--sizes", "4", "32", "--steps", "5", "--min-seconds", "0.05", "--out", str(out)])
    result = json.loads(out.read_text())
    assert [row["num_envs"] for row in result["rows"]] == [4, 32]
    for row in result["rows"]:
        for key in ("exact_steps_per_s", "exact_one_device_steps_per_s", "minimal_jax_steps_per_s", "minimal_numpy_steps_per_s", "exact_over_numpy"):
            assert math.isfinite(row[key]) and row[key] > 0
        # tests/conftest.py gives JAX 2 CPU devices: even batches are split over both.
        assert row["devices"] == 2
    assert result["num_devices"] == 2
    assert result["cpu_count"] >= 1 and result["jax_version"]


def test_train_throughput_measures_sac_and_ppo(tmp_path):
    out = str(tmp_path / "train.json")
    result = train_throughput.main(["--tiny", "--num-envs", "8", "--algos", "sac", "eppo", "--presets", "default", "--out", out])
    rows = {row["algo"]: row for row in result["rows"]}
    assert rows["sac"]["updates_per_s"] > 0 and math.isfinite(rows["sac"]["flops_per_update"])
    assert rows["sac"]["flops_per_update"] > 0 and 0 < rows["sac"]["share_of_matmul_rate"]
    assert rows["eppo"]["env_steps_per_s"] > 0
    assert json.loads(open(out).read())["rows"][0]["algo"] == "sac"

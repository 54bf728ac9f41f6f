"""The benchmark scripts run and write complete, finite JSON (tiny settings)."""

from __future__ import annotations

import json
import math

from benchmarks import env_throughput, train_throughput


def test_env_throughput_writes_rows(tmp_path):
    out = tmp_path / "env.json"
    env_throughput.main(["--sizes", "4", "32", "--steps", "5", "--min-seconds", "0.05", "--out", str(out)])
    result = json.loads(out.read_text())
    assert [row["num_envs"] for row in result["rows"]] == [4, 32]
    for row in result["rows"]:
        for key in ("exact_steps_per_s", "minimal_jax_steps_per_s", "minimal_numpy_steps_per_s", "exact_over_numpy"):
            assert math.isfinite(row[key]) and row[key] > 0
    assert result["cpu_count"] >= 1 and result["jax_version"]


def test_train_throughput_measures_sac_and_ppo(monkeypatch):
    from seac_jax import configs

    def small(name, algo, **kw):
        if algo in configs.OFF_POLICY:
            return configs.default_preset(algo, num_envs=8, actor_widths=(8,), critic_widths=(8,), batch_size=8,
                                          buffer_size=64, warmup_steps=8, updates_per_step=2, substeps=2)
        return configs.ppo_default_preset(algo, num_envs=8, unroll_length=4, minibatches=2, actor_widths=(8,),
                                          critic_widths=(8,), substeps=2)

    monkeypatch.setattr(train_throughput, "preset", small)
    monkeypatch.setattr(train_throughput, "matmul_flop_rate", lambda: 1e9)
    import tempfile, os  # noqa: E401

    out = os.path.join(tempfile.mkdtemp(), "train.json")
    result = train_throughput.main(["--num-envs", "8", "--algos", "sac", "eppo", "--presets", "default", "--out", out])
    rows = {row["algo"]: row for row in result["rows"]}
    assert rows["sac"]["updates_per_s"] > 0 and math.isfinite(rows["sac"]["flops_per_update"])
    assert rows["eppo"]["env_steps_per_s"] > 0
    assert json.loads(open(out).read())["rows"][0]["algo"] == "sac"

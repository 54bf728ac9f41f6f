"""Training throughput of SEAC and SAC per preset: env steps/s, gradient updates/s, compile
time, and the FLOP rate of an update against this CPU's own 256x256 float32 matmuls.

Usage: ``python -m benchmarks.train_throughput [--out results/train_throughput.json]``.
The update's FLOPs come from XLA's cost analysis of the compiled update; the matmul rate is
measured in the same run on (batch x 256) @ (256 x 256) products, the shape of the paper
preset's hidden layers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp

from seac_jax.configs import PRESETS, TrainConfig
from seac_jax.sac import make_sac


def matmul_flop_rate(batch: int = 256, width: int = 256, repeats: int = 256, min_seconds: float = 2.0) -> float:
    """FLOP/s of chained float32 (batch x width) @ (width x width) matmuls, jitted."""
    w = jax.random.normal(jax.random.key(0), (width, width), jnp.float32) / jnp.sqrt(width)
    x = jax.random.normal(jax.random.key(1), (batch, width), jnp.float32)

    @jax.jit
    def chain(x):
        return jax.lax.fori_loop(0, repeats, lambda _, y: jnp.tanh(y @ w), x)

    jax.block_until_ready(chain(x))
    calls, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_seconds:
        x = jax.block_until_ready(chain(x))
        calls += 1
    return calls * repeats * 2 * batch * width * width / (time.perf_counter() - t0)


def measure(config: TrainConfig, iterations: int, repeats: int) -> dict:
    """Compile time and steady-state rates of one preset's training chunk."""
    sac = make_sac(config)
    hp = config.hyperparams()
    state = jax.jit(sac.warmup, donate_argnums=0)(jax.jit(sac.init)(jax.random.key(0), hp))
    chunk = jax.jit(sac.train_iterations, static_argnums=2, donate_argnums=0)
    t0 = time.perf_counter()
    state, _ = chunk(state, hp, iterations)
    jax.block_until_ready(state)
    compile_and_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(repeats):
        state, _ = chunk(state, hp, iterations)
    jax.block_until_ready(state)
    elapsed = time.perf_counter() - t0
    env_steps = repeats * iterations * config.num_envs
    updates = repeats * iterations * config.updates_per_step
    cost = jax.jit(sac.update).lower(state, hp).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    flops_per_update = float(cost.get("flops", float("nan")))
    return dict(
        compile_s=compile_and_first - elapsed / repeats,
        env_steps_per_s=env_steps / elapsed,
        updates_per_s=updates / elapsed,
        flops_per_update=flops_per_update,
        update_flop_rate=flops_per_update * updates / elapsed,
    )


def main(argv=None) -> dict:
    """Run every algorithm and preset and write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/train_throughput.json")
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--algos", nargs="+", default=["seac", "sac"])
    parser.add_argument("--presets", nargs="+", default=["default", "paper"])
    args = parser.parse_args(argv)
    if args.num_envs <= 0:
        parser.error(f"--num-envs must be positive, got {args.num_envs}")
    for p in args.presets:
        if p not in PRESETS:
            parser.error(f"unknown preset {p!r}; choose from {sorted(PRESETS)}")

    matmul = matmul_flop_rate()
    print(f"256x256 float32 matmul rate: {matmul / 1e9:.1f} GFLOP/s")
    rows = []
    for preset in args.presets:
        for algo in args.algos:
            config = PRESETS[preset](algo, num_envs=args.num_envs)
            # About a second of updates per timed chunk.
            iterations = max(1, 256 // config.updates_per_step)
            row = dict(algo=algo, preset=preset, num_envs=args.num_envs, updates_per_step=config.updates_per_step,
                       **measure(config, iterations, repeats=3))
            row["share_of_matmul_rate"] = row["update_flop_rate"] / matmul
            rows.append(row)
            print(
                f"{preset:>8} {algo:>5}: {row['env_steps_per_s']:>10.0f} env steps/s  {row['updates_per_s']:>7.1f} updates/s  "
                f"compile {row['compile_s']:.1f} s  update {row['flops_per_update'] / 1e9:.3f} GFLOP "
                f"= {row['update_flop_rate'] / 1e9:.1f} GFLOP/s ({100 * row['share_of_matmul_rate']:.0f}% of matmul)"
            )
    result = dict(
        benchmark="train_throughput",
        matmul_flop_rate=matmul,
        jax_version=jax.__version__,
        cpu_count=os.cpu_count(),
        machine=platform.machine(),
        rows=rows,
    )
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()

"""Env steps per second of PointMassEnv, vmapped in a jitted lax.scan, vs minimal baselines.

Runs a simple goal-seeking policy (so that tasks finish and auto-reset happens) over
1 to 65 536 envs and writes a JSON file. Printed side by side in the same run:

* ``exact``: ``PointMassEnv`` with ``auto_reset_batch``: the adaptive piecewise-exact
  physics, swept crash test and fresh random tasks for the envs that finished.
* ``minimal_jax``: a one-step explicit Euler point mass with the same policy and
  auto-reset, no substeps, no event handling: what the physics costs is the gap.
* ``minimal_numpy``: the same minimal task vectorised in NumPy.

Usage: ``python -m benchmarks.env_throughput [--out results/env_throughput.json]``.
"""

from __future__ import annotations

import argparse
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.results_io import write_result
from seac_jax.env import EnvParams, PointMassEnv, auto_reset_batch

BATCH_SIZES = (1, 16, 256, 1024, 4096, 16384, 65536)


def goal_seeking(obs: jax.Array) -> jax.Array:
    """Short steps of a force toward the goal: finishes tasks so resets happen."""
    to_goal = obs[4:6] - obs[0:2]
    return jnp.concatenate([jnp.full((1,), -0.6, obs.dtype), jnp.clip(3.0 * to_goal, -1.0, 1.0)])


def time_scan(run, state, steps_per_call: int, num_envs: int, min_seconds: float):
    """Compile, then time repeated calls until min_seconds; returns (steps/s, compile s)."""
    t0 = time.perf_counter()
    state = jax.block_until_ready(run(state))
    compile_s = time.perf_counter() - t0
    calls, t0 = 0, time.perf_counter()
    while True:
        state = jax.block_until_ready(run(state))
        calls += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= min_seconds:
            break
    return calls * steps_per_call * num_envs / elapsed, compile_s


def exact_env_runner(num_envs: int, steps: int, params: EnvParams):
    """Jitted scan of ``steps`` auto-reset steps of PointMassEnv over ``num_envs``."""
    env = PointMassEnv(params)

    def body(states, _):
        actions = jax.vmap(goal_seeking)(states.obs)
        return auto_reset_batch(env, states, actions), None

    # No donation: a fresh state shares one buffer between obs and final_obs.
    run = jax.jit(lambda s: jax.lax.scan(body, s, None, steps)[0])
    states = jax.vmap(env.reset)(jax.random.split(jax.random.key(0), num_envs))
    return run, states


class MinimalState(NamedTuple):
    """Minimal task: one Euler step per action, no events but reaching the goal."""

    pos: jax.Array
    vel: jax.Array
    goal: jax.Array
    key: jax.Array


def minimal_jax_runner(num_envs: int, steps: int):
    """A one-step JAX point mass with goal-seeking control and batch-level resets."""
    dt, accel_per_unit, friction_accel = 0.2, 5.0, 1.765

    def step(s: MinimalState, _):
        to_goal = s.goal - s.pos
        accel = jnp.clip(3.0 * to_goal, -1.0, 1.0) * accel_per_unit - friction_accel * jnp.sign(s.vel)
        vel = jnp.clip(s.vel + accel * dt, -2.0, 2.0)
        pos = jnp.clip(s.pos + vel * dt, -1.0, 1.0)
        done = jnp.sum((pos - s.goal) ** 2, axis=-1, keepdims=True) < 0.05**2
        key, sub = jax.random.split(s.key)
        fresh = jax.random.uniform(sub, (2,) + pos.shape, minval=-1.0, maxval=1.0)
        return MinimalState(
            jnp.where(done, fresh[0], pos), jnp.where(done, 0.0, vel), jnp.where(done, fresh[1], s.goal), key
        ), None

    run = jax.jit(lambda s: jax.lax.scan(step, s, None, steps)[0], donate_argnums=0)
    k1, k2 = jax.random.split(jax.random.key(1))
    state = MinimalState(
        jax.random.uniform(k1, (num_envs, 2), minval=-1, maxval=1),
        jnp.zeros((num_envs, 2)),
        jax.random.uniform(k2, (num_envs, 2), minval=-1, maxval=1),
        jax.random.key(2),
    )
    return run, state


def minimal_numpy_steps_per_s(num_envs: int, min_seconds: float) -> float:
    """The minimal task vectorised in NumPy, one step at a time."""
    rng = np.random.default_rng(0)
    pos = rng.uniform(-1, 1, (num_envs, 2)).astype(np.float32)
    goal = rng.uniform(-1, 1, (num_envs, 2)).astype(np.float32)
    vel = np.zeros_like(pos)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_seconds:
        for _ in range(10):
            accel = np.clip(3.0 * (goal - pos), -1.0, 1.0) * 5.0 - 1.765 * np.sign(vel)
            vel = np.clip(vel + accel * 0.2, -2.0, 2.0)
            pos = np.clip(pos + vel * 0.2, -1.0, 1.0)
            done = np.sum((pos - goal) ** 2, axis=-1, keepdims=True) < 0.05**2
            fresh = rng.uniform(-1, 1, (2,) + pos.shape).astype(np.float32)
            pos = np.where(done, fresh[0], pos)
            goal = np.where(done, fresh[1], goal)
            vel = np.where(done, 0.0, vel)
            steps += 1
    return steps * num_envs / (time.perf_counter() - t0)


def main(argv=None) -> dict:
    """Run the sweep and write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/env_throughput.json")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(BATCH_SIZES))
    parser.add_argument("--steps", type=int, default=100, help="env steps per jitted call")
    parser.add_argument("--min-seconds", type=float, default=2.0)
    args = parser.parse_args(argv)
    bad = [n for n in args.sizes if n <= 0]
    if bad or args.steps <= 0 or not args.min_seconds > 0:
        parser.error(f"sizes, --steps and --min-seconds must be positive (got sizes={args.sizes}, steps={args.steps}, min_seconds={args.min_seconds})")

    params = EnvParams()
    rows = []
    print(f"{'envs':>7} {'exact M/s':>10} {'minimal JAX M/s':>16} {'minimal NumPy M/s':>18} {'exact/NumPy':>12}")
    for n in args.sizes:
        run, state = exact_env_runner(n, args.steps, params)
        exact, exact_compile = time_scan(run, state, args.steps, n, args.min_seconds)
        run, state = minimal_jax_runner(n, args.steps)
        minimal, _ = time_scan(run, state, args.steps, n, args.min_seconds)
        numpy_rate = minimal_numpy_steps_per_s(n, args.min_seconds)
        rows.append(
            dict(
                num_envs=n,
                exact_steps_per_s=exact,
                exact_compile_s=exact_compile,
                minimal_jax_steps_per_s=minimal,
                minimal_numpy_steps_per_s=numpy_rate,
                exact_over_numpy=exact / numpy_rate,
            )
        )
        print(f"{n:>7} {exact / 1e6:>10.3f} {minimal / 1e6:>16.3f} {numpy_rate / 1e6:>18.3f} {exact / numpy_rate:>12.2f}")
    result = dict(
        benchmark="env_throughput",
        substeps=params.substeps,
        steps_per_call=args.steps,
        rows=rows,
    )
    return write_result(args.out, result)


if __name__ == "__main__":
    main()

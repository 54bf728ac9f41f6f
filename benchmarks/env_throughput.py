"""Env steps per second of PointMassEnv, vmapped in a jitted lax.scan, vs minimal baselines.

Runs a simple goal-seeking policy (so that tasks finish and auto-reset happens) over
1 to 65 536 envs and writes a JSON file. Printed side by side in the same run:

* ``exact``: ``PointMassEnv`` stepped as Brax and gymnax code batch an env,
  ``jax.vmap(auto_reset_step)``: the exact phase physics, swept crash test and fresh
  random tasks (spawn rules) for the envs that finished. Under ``vmap`` it runs
  ``auto_reset_batch``, which is also timed by itself on one device (``batch_one_device``):
  ``vmap_over_batch`` is the ratio of the two on one device, timed in turns, call by call.
* ``minimal_jax``: the task with one explicit Euler step per action (friction, speed
  limit, walls, end-point crash and goal tests, reward, observation, time limit, fresh
  uniform tasks), no event solving: what exact physics costs is the gap.
* ``minimal_numpy``: the same minimal task vectorised in NumPy (one core).

The JAX versions run with the envs split over the local devices (``seac_jax.devices``;
run as a script, JAX gets one CPU device per core), each device stepping its share in
its own single-core program; ``exact`` is also timed on one device alone, so what the
second core adds is visible. A batch that does not split evenly runs on one device.

Usage: ``python -m benchmarks.env_throughput [--out results/env_throughput.json] [--devices N]``.
"""

from __future__ import annotations

import argparse
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.results_io import write_result
from seac_jax.devices import env_mesh, over_devices, shard_envs, use_cpu_cores
from seac_jax.env import EnvParams, PointMassEnv, auto_reset_batch, auto_reset_step

BATCH_SIZES = (1, 16, 256, 1024, 4096, 16384, 65536)


def goal_seeking(obs: jax.Array) -> jax.Array:
    """Short steps of a force toward the goal: finishes tasks so resets happen."""
    to_goal = obs[4:6] - obs[0:2]
    return jnp.concatenate([jnp.full((1,), -0.6, obs.dtype), jnp.clip(3.0 * to_goal, -1.0, 1.0)])


def time_runs(runs, steps_per_call: int, num_envs: int, min_seconds: float):
    """Compile each (run, state), then call them in turn until each has run min_seconds.

    Returns (steps/s of each, compile s of each). Taking turns call by call, several runs
    see the same machine, so a drift of its speed moves them alike and their ratio holds.
    """
    states, compile_s = [], []
    for run, state in runs:
        t0 = time.perf_counter()
        states.append(jax.block_until_ready(run(state)))
        compile_s.append(time.perf_counter() - t0)
    spent, calls = [0.0] * len(runs), [0] * len(runs)
    while min(spent) < min_seconds:
        for i, (run, _) in enumerate(runs):
            t0 = time.perf_counter()
            states[i] = jax.block_until_ready(run(states[i]))
            spent[i] += time.perf_counter() - t0
            calls[i] += 1
    return [c * steps_per_call * num_envs / t for c, t in zip(calls, spent)], compile_s


def exact_env_runner(num_envs: int, steps: int, params: EnvParams, num_devices: int = 1, batched_call: bool = False):
    """Jitted scan of ``steps`` auto-reset steps of PointMassEnv over ``num_envs``, split over ``num_devices``.

    ``jax.vmap(auto_reset_step)``, or ``auto_reset_batch`` called directly with ``batched_call``.
    """
    env = PointMassEnv(params)

    def body(states, _):
        actions = jax.vmap(goal_seeking)(states.obs)
        if batched_call:
            return auto_reset_batch(env, states, actions), None
        return jax.vmap(auto_reset_step, in_axes=(None, 0, 0))(env, states, actions), None

    # No donation: a fresh state shares one buffer between obs and final_obs.
    mesh = env_mesh(num_devices)
    run = over_devices(lambda s: jax.lax.scan(body, s, None, steps)[0], mesh)
    states = jax.vmap(env.reset)(jax.random.split(jax.random.key(0), num_envs))
    return run, shard_envs(states, mesh)


class MinimalState(NamedTuple):
    """The task with one explicit Euler step per action: what a minimal version computes."""

    pos: jax.Array
    vel: jax.Array
    goal: jax.Array
    obstacle: jax.Array
    steps: jax.Array
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    key: jax.Array
    """One key per device (shape (devices,)): each draws its own fresh tasks."""


# The task's constants (EnvParams defaults), written out for the minimal versions.
_MASS, _FRICTION_ACC, _FORCE, _VMAX, _RADIUS, _MAX_STEPS = 20.0, 0.18 * 9.80665, 100.0, 2.0, 0.05, 500


def _minimal_obs(xp, pos, obstacle, goal, vel, duration, force):
    return xp.concatenate([pos, obstacle, goal, vel / _VMAX, duration[:, None], force / _FORCE], axis=1)


def minimal_jax_runner(num_envs: int, steps: int, num_devices: int = 1):
    """The task in JAX with one Euler step per action: friction against the velocity, the
    speed-magnitude limit, walls (clip), end-point crash and goal tests, the reward, the
    11-number observation, the time limit and fresh uniform tasks on reset; no event
    solving, no swept tests, no spawn rules. Vectorised by hand over the batch."""

    def step(s: MinimalState, _):
        to_goal = s.goal - s.pos
        force = jnp.clip(3.0 * to_goal, -1.0, 1.0) * _FORCE
        duration = jnp.full(s.pos.shape[:1], 0.01 + 0.5 * (1.0 - 0.6) * 0.99)
        dt = duration[:, None]
        speed = jnp.sqrt(jnp.sum(s.vel**2, axis=1, keepdims=True))
        friction = _FRICTION_ACC * s.vel / jnp.maximum(speed, 1e-9)
        vel = s.vel + (force / _MASS - friction) * dt
        vel = vel * jnp.minimum(1.0, _VMAX / jnp.maximum(jnp.sqrt(jnp.sum(vel**2, axis=1, keepdims=True)), 1e-9))
        pos = s.pos + vel * dt
        vel = jnp.where(jnp.abs(pos) >= 1.0, 0.0, vel)
        pos = jnp.clip(pos, -1.0, 1.0)
        crashed = jnp.sum((pos - s.obstacle) ** 2, axis=1) <= _RADIUS**2
        reached = (jnp.sum((pos - s.goal) ** 2, axis=1) <= _RADIUS**2) & ~crashed
        n_steps = s.steps + 1
        distance = jnp.sqrt(jnp.sum((pos - s.goal) ** 2, axis=1))
        reward = jnp.where(reached, 100.0, jnp.where(crashed, -100.0, -distance)) - 1.0 - duration
        done = reached | crashed | (n_steps >= _MAX_STEPS)
        key, sub = jax.random.split(s.key[0])
        fresh = jax.random.uniform(sub, (3,) + pos.shape, minval=-1.0, maxval=1.0)
        d = done[:, None]
        pos = jnp.where(d, fresh[0], pos)
        vel = jnp.where(d, 0.0, vel)
        goal = jnp.where(d, fresh[1], s.goal)
        obstacle = jnp.where(d, fresh[2], s.obstacle)
        n_steps = jnp.where(done, 0, n_steps)
        obs = _minimal_obs(jnp, pos, obstacle, goal, vel, duration, force)
        return MinimalState(pos, vel, goal, obstacle, n_steps, obs, reward, done, key[None]), None

    mesh = env_mesh(num_devices)
    run = over_devices(lambda s: jax.lax.scan(step, s, None, steps)[0], mesh, donate=True)
    k1, k2, k3 = jax.random.split(jax.random.key(1), 3)
    pos = jax.random.uniform(k1, (num_envs, 2), minval=-1, maxval=1)
    state = MinimalState(
        pos,
        jnp.zeros((num_envs, 2)),
        jax.random.uniform(k2, (num_envs, 2), minval=-1, maxval=1),
        jax.random.uniform(k3, (num_envs, 2), minval=-1, maxval=1),
        jnp.zeros((num_envs,), jnp.int32),
        jnp.zeros((num_envs, 11)),
        jnp.zeros((num_envs,)),
        jnp.zeros((num_envs,), bool),
        jax.random.split(jax.random.key(2), num_devices),
    )
    return run, shard_envs(state, mesh)


def minimal_numpy_steps_per_s(num_envs: int, min_seconds: float) -> float:
    """The same minimal task in NumPy (float32), fresh tasks drawn only for finished envs."""
    rng = np.random.default_rng(0)
    f32 = np.float32
    pos = rng.uniform(-1, 1, (num_envs, 2)).astype(f32)
    goal = rng.uniform(-1, 1, (num_envs, 2)).astype(f32)
    obstacle = rng.uniform(-1, 1, (num_envs, 2)).astype(f32)
    vel = np.zeros_like(pos)
    n_steps = np.zeros(num_envs, np.int32)
    duration = np.full(num_envs, 0.01 + 0.5 * (1.0 - 0.6) * 0.99, f32)
    dt = duration[:, None]
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_seconds:
        for _ in range(10):
            force = np.clip(3.0 * (goal - pos), -1.0, 1.0) * f32(_FORCE)
            speed = np.sqrt(np.sum(vel**2, axis=1, keepdims=True))
            vel = vel + (force / f32(_MASS) - f32(_FRICTION_ACC) * vel / np.maximum(speed, f32(1e-9))) * dt
            vel = vel * np.minimum(f32(1.0), f32(_VMAX) / np.maximum(np.sqrt(np.sum(vel**2, axis=1, keepdims=True)), f32(1e-9)))
            pos = pos + vel * dt
            vel[np.abs(pos) >= 1.0] = 0.0
            np.clip(pos, -1.0, 1.0, out=pos)
            crashed = np.sum((pos - obstacle) ** 2, axis=1) <= _RADIUS**2
            reached = (np.sum((pos - goal) ** 2, axis=1) <= _RADIUS**2) & ~crashed
            n_steps += 1
            distance = np.sqrt(np.sum((pos - goal) ** 2, axis=1))
            reward = np.where(reached, f32(100.0), np.where(crashed, f32(-100.0), -distance)) - f32(1.0) - duration  # noqa: F841
            done = reached | crashed | (n_steps >= _MAX_STEPS)
            idx = np.nonzero(done)[0]
            if idx.size:
                fresh = rng.uniform(-1, 1, (3, idx.size, 2)).astype(f32)
                pos[idx], goal[idx], obstacle[idx] = fresh[0], fresh[1], fresh[2]
                vel[idx] = 0.0
                n_steps[idx] = 0
            obs = _minimal_obs(np, pos, obstacle, goal, vel, duration, force)  # noqa: F841
            steps += 1
    return steps * num_envs / (time.perf_counter() - t0)


def main(argv=None) -> dict:
    """Run the sweep and write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/env_throughput.json")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(BATCH_SIZES))
    parser.add_argument("--steps", type=int, default=100, help="env steps per jitted call")
    parser.add_argument("--min-seconds", type=float, default=2.0)
    parser.add_argument(
        "--devices", type=int, default=0,
        help="devices to split the envs over (default 0: one CPU device per core, or all there are once JAX has started)",
    )
    args = parser.parse_args(argv)
    bad = [n for n in args.sizes if n <= 0]
    if bad or args.steps <= 0 or not args.min_seconds > 0 or args.devices < 0:
        parser.error(
            f"sizes, --steps and --min-seconds must be positive and --devices >= 0 (got sizes={args.sizes}, "
            f"steps={args.steps}, min_seconds={args.min_seconds}, devices={args.devices})"
        )
    available = use_cpu_cores(args.devices or None)
    if args.devices > available:
        parser.error(f"--devices {args.devices}: JAX has {available} devices here (it had started before they could be added)")
    devices = args.devices or available

    params = EnvParams()
    rows = []
    print(f"{'envs':>7} {'devices':>7} {'exact M/s':>10} {'exact 1-dev':>11} {'vmap/batch':>10} {'minimal JAX M/s':>16} "
          f"{'minimal NumPy M/s':>18} {'exact/NumPy':>12}")
    for n in args.sizes:
        used = devices if n % devices == 0 else 1
        # jax.vmap(auto_reset_step) and auto_reset_batch on one device, timed in turns.
        (exact_one, batch_one), (exact_compile, _) = time_runs(
            [exact_env_runner(n, args.steps, params, 1), exact_env_runner(n, args.steps, params, 1, batched_call=True)],
            args.steps, n, args.min_seconds,
        )
        exact = exact_one
        if used > 1:
            run, state = exact_env_runner(n, args.steps, params, used)
            (exact,), (exact_compile,) = time_runs([(run, state)], args.steps, n, args.min_seconds)
        run, state = minimal_jax_runner(n, args.steps, used)
        (minimal,), _ = time_runs([(run, state)], args.steps, n, args.min_seconds)
        numpy_rate = minimal_numpy_steps_per_s(n, args.min_seconds)
        rows.append(
            dict(
                num_envs=n,
                devices=used,
                exact_steps_per_s=exact,
                exact_one_device_steps_per_s=exact_one,
                batch_one_device_steps_per_s=batch_one,
                vmap_over_batch=exact_one / batch_one,
                exact_compile_s=exact_compile,
                minimal_jax_steps_per_s=minimal,
                minimal_numpy_steps_per_s=numpy_rate,
                exact_over_numpy=exact / numpy_rate,
            )
        )
        print(
            f"{n:>7} {used:>7} {exact / 1e6:>10.3f} {exact_one / 1e6:>11.3f} {exact_one / batch_one:>10.2f} {minimal / 1e6:>16.3f} "
            f"{numpy_rate / 1e6:>18.3f} {exact / numpy_rate:>12.2f}"
        )
    result = dict(
        benchmark="env_throughput",
        substeps=params.substeps,
        steps_per_call=args.steps,
        num_devices=devices,
        rows=rows,
    )
    return write_result(args.out, result)


if __name__ == "__main__":
    main()

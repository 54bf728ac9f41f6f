"""Peers on the same env and machine: Brax's own SAC and PPO trainers through the env's Brax
API, and a plain single-env Python loop (the way the authors' code runs).

Brax's trainers get our default preset's settings where they have one (envs, networks,
batch, learning rate, discount, reward scale, updates per step, rollout shape) so the
comparison is of implementations, not of tuning. Their wrappers are Brax's own: its
``AutoResetWrapper`` restarts a finished env from the task it first drew (our trainers draw a
fresh task), and its evaluation always runs the full 500 steps. Brax's PPO has no learning-rate
decay: it trains at our initial rate throughout (ours falls to 1% of it), so its final success
is not ours to compare; its time to 95% comes early, while both rates are near the initial one.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from seac_jax.compilation_cache import cache_use
from seac_jax.configs import FIXED_RATE_DURATION, default_preset, paper_preset
from seac_jax.env import EnvParams, PointMassEnv
from seac_jax.algos.sac import make_sac
from seac_jax.learning_curve import reaches


def run_name(kind: str, elastic: bool) -> str:
    """The report's name of a Brax run: brax_{sac,ppo}_{5hz,elastic}."""
    return f"brax_{kind}_{'elastic' if elastic else '5hz'}"


def our_algo(kind: str, elastic: bool) -> str:
    """Our algorithm a Brax run is set beside (and whose default preset it takes)."""
    return {("sac", False): "sac", ("sac", True): "seac", ("ppo", False): "ppo", ("ppo", True): "eppo"}[kind, elastic]


class _Stop(Exception):
    """Raised from Brax's progress callback to stop a run (its budget spent, or its success level reached)."""


def brax_run(kind: str, elastic: bool, budget_s: float, num_timesteps: int | None = None,
             progress: Callable[[str], None] | None = None, small: bool = False, seed: int = 0,
             until_success: float | None = None) -> dict:
    """One Brax trainer (``kind`` sac or ppo, at 5 Hz or ``elastic``) on PointMassEnv, with our
    default preset's settings (``small``: a smoke test's); stops at the first evaluation after
    ``budget_s`` or, with ``until_success``, at the first after some training whose success rate reaches it."""
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as sac

    params = EnvParams(substeps=4) if small else EnvParams()
    env = PointMassEnv(params, fixed_duration=None if elastic else FIXED_RATE_DURATION)
    name = run_name(kind, elastic)
    cfg = default_preset(our_algo(kind, elastic))
    steps = num_timesteps or cfg.total_steps
    num_evals = 3 if small else max(2, steps // EVAL_EVERY[kind])
    if kind == "sac":
        num_envs = 16 if small else cfg.num_envs
        kwargs = dict(
            num_timesteps=steps, episode_length=500, num_envs=num_envs,
            num_eval_envs=16 if small else cfg.eval_episodes, learning_rate=cfg.actor_lr, discounting=cfg.gamma,
            batch_size=16 if small else cfg.batch_size, reward_scaling=cfg.reward_scale, tau=cfg.tau,
            min_replay_size=64 if small else cfg.warmup_steps, max_replay_size=1024 if small else cfg.buffer_size,
            grad_updates_per_step=2 if small else cfg.updates_per_step, deterministic_eval=True,
            network_factory=functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=cfg.actor_widths),
            num_evals=num_evals,
        )
        trainer = sac.train
        updates_per_env_step = kwargs["grad_updates_per_step"] / num_envs
    else:
        num_envs = 16 if small else cfg.num_envs
        unroll = 4 if small else cfg.unroll_length
        minibatches = 2 if small else cfg.minibatches
        kwargs = dict(
            num_timesteps=steps, episode_length=500, num_envs=num_envs,
            num_eval_envs=16 if small else cfg.eval_episodes, learning_rate=cfg.learning_rate,
            entropy_cost=cfg.entropy_coef, discounting=cfg.gamma, unroll_length=unroll,
            batch_size=num_envs // minibatches, num_minibatches=minibatches, num_updates_per_batch=cfg.epochs,
            normalize_observations=cfg.normalize_obs, reward_scaling=cfg.reward_scale, clipping_epsilon=cfg.clip_eps,
            gae_lambda=cfg.gae_lambda, max_grad_norm=cfg.max_grad_norm, deterministic_eval=True,
            num_evals=num_evals,
            network_factory=functools.partial(
                ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=cfg.actor_widths,
                value_hidden_layer_sizes=cfg.critic_widths, activation=jax.nn.relu,
            ),
        )
        trainer = ppo.train
        updates_per_env_step = cfg.epochs * minibatches / (num_envs * unroll)
    curve: list[dict] = []
    start, cache_before = time.perf_counter(), cache_use()

    def on_eval(step, metrics):
        if "eval/episode_reached_goal" not in metrics:
            return
        point = {
            "env_steps": int(step),
            "wall_time": time.perf_counter() - start,
            "success_rate": float(metrics["eval/episode_reached_goal"]),
            "mean_return": float(metrics["eval/episode_reward"]),
            # Brax sums each env metric over the episode: "elapsed" sums to the task time;
            # the episode length is the number of control steps.
            "mean_control_steps": float(metrics["eval/avg_episode_length"]),
            "mean_task_time": float(metrics["eval/episode_elapsed"]),
        }
        curve.append(point)
        if progress is not None:
            progress(f"{name}: {point['env_steps']:>10,} steps  {point['wall_time']:6.0f} s  success {point['success_rate']:.3f}")
        if point["wall_time"] > budget_s:
            stopped.append("budget")
            raise _Stop
        # Brax's trainer also evaluates before any training; the race counts trained evaluations.
        if until_success is not None and step > 0 and reaches(point["success_rate"], until_success):
            stopped.append("success")
            raise _Stop

    stopped: list[str] = []
    # Brax's wrappers mix int32 and float32; allow it inside Brax's code only.
    with jax.numpy_dtype_promotion("standard"), jax.numpy_rank_promotion("allow"):
        try:
            trainer(environment=env, progress_fn=on_eval, seed=seed, **kwargs)
        except _Stop:
            pass
    wall = time.perf_counter() - start
    trained_steps = curve[-1]["env_steps"] if curve else 0
    return {
        "name": name,
        "settings": {k: v for k, v in kwargs.items() if k != "network_factory"} | {"hidden": list(cfg.actor_widths)},
        "curve": curve,
        "wall_s": wall,
        "stopped_by_budget": stopped == ["budget"],
        "compilation": cache_use().since(cache_before)._asdict(),
        "env_steps": trained_steps,
        # Over the whole run, evaluations and compilation included (as for ours).
        "env_steps_per_s": trained_steps / wall if wall > 0 else float("nan"),
        "updates_per_s": trained_steps * updates_per_env_step / wall if wall > 0 else float("nan"),
    }


# Env steps between evaluations: SAC every 100 k (as ours), PPO every 200 k (ours: 2 M), so
# the times to a success rate are as fine whatever the preset's total.
EVAL_EVERY = {"sac": 100_000, "ppo": 200_000}
# (trainer, elastic) of every Brax run; a tiny run (a smoke test) runs each trainer once,
# on one env each: the four runs differ only in the env's fixed_duration.
VARIANTS = (("sac", False), ("sac", True), ("ppo", False), ("ppo", True))
TINY_VARIANTS = (("sac", True), ("ppo", False))


def run_names(tiny: bool = False) -> list[str]:
    """The names of the Brax runs a report makes (``TINY_VARIANTS``' with ``tiny``)."""
    return [run_name(*variant) for variant in (TINY_VARIANTS if tiny else VARIANTS)]


def brax_trainers(budget_s: float, progress=None, tiny: bool = False, num_timesteps: int | None = None,
                  kept: dict[str, dict] | None = None) -> dict[str, dict]:
    """Brax's sac.train and ppo.train on PointMassEnv, 5 Hz and elastic (``TINY_VARIANTS`` with
    ``tiny``), each capped at budget_s; the runs ``kept`` names are kept, not run again."""
    kept = kept or {}
    out = {}
    for kind, elastic in TINY_VARIANTS if tiny else VARIANTS:
        name = run_name(kind, elastic)
        out[name] = kept[name] if name in kept else brax_run(kind, elastic, budget_s, num_timesteps, progress, tiny)
    return out


def python_loop(seconds: float = 5.0, small: bool = False) -> dict:
    """One env, one step at a time from Python (jitted step), and one SAC update at a time.

    Measures env steps/s with a random policy and auto-reset in Python, and gradient
    updates/s of the paper preset's SAC update called from Python one by one.
    """
    env = PointMassEnv(EnvParams(substeps=4) if small else EnvParams())
    step = jax.jit(env.step)
    reset = jax.jit(env.reset)
    rng = np.random.default_rng(0)
    key = jax.random.key(0)
    state = reset(key)
    jax.block_until_ready(step(state, jnp.zeros(3)))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        state = step(state, jnp.asarray(rng.uniform(-1, 1, 3), jnp.float32))
        steps += 1
        if float(state.done) > 0.5:  # the Python-side check every single-env loop makes
            key, k = jax.random.split(key)
            state = reset(k)
    env_sps = steps / (time.perf_counter() - start)

    cfg = paper_preset("seac", num_envs=1, updates_per_step=1, buffer_size=1024 if small else 100_000,
                       warmup_steps=256, actor_widths=(32,) if small else (256, 256),
                       critic_widths=(32,) if small else (256, 256))
    trainer = make_sac(cfg)
    hp = cfg.hyperparams()
    sac_state = jax.jit(trainer.warmup)(jax.jit(trainer.init)(jax.random.key(1), hp), hp)
    update = jax.jit(trainer.update)
    sac_state, _ = update(sac_state, hp)
    jax.block_until_ready(sac_state)
    updates, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        sac_state, metrics = update(sac_state, hp)
        float(metrics.critic_loss)  # a Python loop reads its losses (logging) every update
        updates += 1
    return {
        "env_steps_per_s": env_sps,
        "updates_per_s": updates / (time.perf_counter() - start),
        "update_network": list(cfg.actor_widths),
    }

"""The algorithm registry: each name's trainer family, env (elastic or 5 Hz) and config
class, and the builders every entry point uses (``make_algorithm``, ``make_train``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax

from seac_jax.algos.trainer import Trainer
from seac_jax.configs import FIXED_RATE_DURATION, Config, PPOConfig, SACConfig
from seac_jax.env import EnvParams, PointMassEnv
from seac_jax.plan import step_plan


class AlgoSpec(NamedTuple):
    """What an algorithm name stands for."""

    family: str
    """Trainer family: 'sac' (off-policy) or 'ppo' (on-policy)."""
    elastic: bool
    """Whether the policy chooses each step's duration (else a fixed 5 Hz)."""
    config_class: type
    """Its config dataclass."""
    description: str
    """One line for --help."""


REGISTRY: dict[str, AlgoSpec] = {
    "seac": AlgoSpec("sac", True, SACConfig, "SEAC: SAC on the elastic env (the policy picks each duration)"),
    "sac": AlgoSpec("sac", False, SACConfig, "SAC on the paper's fixed 5 Hz env"),
    "ppo": AlgoSpec("ppo", False, PPOConfig, "PPO on the paper's fixed 5 Hz env"),
    "eppo": AlgoSpec("ppo", True, PPOConfig, "elastic PPO (the policy picks each duration)"),
}
ALGOS = tuple(REGISTRY)


def spec(algo: str) -> AlgoSpec:
    """The registry entry of an algorithm name; ValueError naming the allowed ones."""
    if algo not in REGISTRY:
        raise ValueError(f"algo={algo!r} is not one of {list(ALGOS)}")
    return REGISTRY[algo]


def make_env(config: Config) -> PointMassEnv:
    """The env an algorithm trains on: elastic for seac/eppo, 5 Hz for sac/ppo."""
    params = EnvParams(substeps=config.substeps)
    return PointMassEnv(params, fixed_duration=None if spec(config.algo).elastic else FIXED_RATE_DURATION)


def make_algorithm(config: Config) -> Trainer:
    """The trainer of a config, built by its algorithm's family."""
    from seac_jax.algos import ppo, sac

    builders: dict[str, Callable[[Config], Trainer]] = {"sac": sac.make_sac, "ppo": ppo.make_ppo}
    return builders[spec(config.algo).family](config)


def make_train(config: Config) -> Callable[[jax.Array, object], tuple[object, object]]:
    """A pure ``train(key, hp) -> (state, mean metrics)`` for the whole run's step plan.

    ``jax.jit(jax.vmap(make_train(cfg), in_axes=(0, None)))(keys, cfg.hyperparams())``
    trains one agent per key in a single program, exactly as ``train()`` trains each.
    """
    trainer = make_algorithm(config)
    iterations = step_plan(config).iterations

    def train(key: jax.Array, hp):
        return trainer.train_iterations(trainer.warmup(trainer.init(key, hp)), hp, iterations)

    return train

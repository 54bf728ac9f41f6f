"""The algorithm registry: each name's trainer family, env (elastic or 5 Hz) and config class."""

from __future__ import annotations

from typing import NamedTuple

from seac_jax.configs import FIXED_RATE_DURATION, Config, PPOConfig, SACConfig
from seac_jax.env import EnvParams, PointMassEnv
from seac_jax.networks import GaussianPolicy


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




def env_and_policy(config: Config) -> tuple[PointMassEnv, GaussianPolicy]:
    """The env of a config and the policy network acting in it."""
    env = make_env(config)
    return env, GaussianPolicy(config.actor_widths, env.action_size)

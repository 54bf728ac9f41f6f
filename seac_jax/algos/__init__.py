"""The algorithms: each trainer family's builder, and what every entry point builds with
(``make_env``, ``make_algorithm``, ``make_train``; the name registry is ``configs.REGISTRY``)."""

from __future__ import annotations

from collections.abc import Callable

import jax

from seac_jax.algos import ppo, sac
from seac_jax.algos.trainer import Trainer, make_env
from seac_jax.configs import ALGOS, REGISTRY, AlgoSpec, Config, spec
from seac_jax.plan import step_plan

__all__ = ["ALGOS", "REGISTRY", "AlgoSpec", "Trainer", "make_algorithm", "make_env", "make_train", "spec"]


# Each trainer family's builder.
BUILDERS: dict[str, Callable[[Config], Trainer]] = {"sac": sac.make_sac, "ppo": ppo.make_ppo}


def make_algorithm(config: Config) -> Trainer:
    """The trainer of a config, built by its algorithm's family."""
    return BUILDERS[spec(config.algo).family](config)


def make_train(config: Config) -> Callable[[jax.Array, object], tuple[object, object]]:
    """A pure ``train(key, hp) -> (state, mean metrics)`` for the whole run's step plan.

    ``jax.jit(jax.vmap(make_train(cfg), in_axes=(0, None)))(keys, cfg.hyperparams())``
    trains one agent per key in a single program, exactly as ``train()`` trains each.
    """
    trainer = make_algorithm(config)
    iterations = step_plan(config).iterations

    def train(key: jax.Array, hp):
        return trainer.train_iterations(trainer.warmup(trainer.init(key, hp), hp), hp, iterations)

    return train

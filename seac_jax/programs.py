"""The jitted programs of a run, for one seed or several vmapped, and the keys they start from.

Seed ``s`` of a several-seed run is the same computation as a run of seed ``s`` alone: its
train key and its evaluation keys are split from ``jax.random.key(s)`` the same way.
``programs_for`` builds a config's programs once per process: the seed and the traced
hyperparameters are data, so another seed or another learning rate compiles nothing new.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import numpy as np

from seac_jax.algos import make_algorithm
from seac_jax.algos.trainer import Trainer
from seac_jax.configs import Config


class Programs(NamedTuple):
    """The compiled-once functions the training loop calls."""

    init: Callable
    """(train keys, hp) -> fresh state."""
    warmup: Callable
    """state -> state after the warm-up (donates its input)."""
    chunk: Callable
    """(state, hp, iterations) -> (state, mean metrics); donates the state."""
    evaluate: Callable
    """(state, keys) -> per-task EvalMetrics."""
    split: Callable
    """eval keys -> (next eval keys, keys for this evaluation)."""


def _split_pair(key):
    first, second = jax.random.split(key)
    return first, second


def run_keys(seeds: int | Sequence[int]) -> tuple[jax.Array, jax.Array]:
    """(train key, evaluation key) of one seed, or stacked ones of several."""
    if isinstance(seeds, int):
        return _split_pair(jax.random.key(seeds))
    return jax.vmap(_split_pair)(jax.vmap(jax.random.key)(np.asarray(seeds, np.uint32)))


def make_programs(trainer: Trainer, vmapped: bool) -> Programs:
    """jit the trainer's functions, vmapped over a leading seed axis when ``vmapped``."""
    over = (lambda f, **kw: jax.vmap(f, **kw)) if vmapped else (lambda f, **kw: f)
    return Programs(
        init=jax.jit(over(trainer.init, in_axes=(0, None))),
        warmup=jax.jit(over(trainer.warmup), donate_argnums=0),
        chunk=jax.jit(over(trainer.train_iterations, in_axes=(0, None, None)), donate_argnums=0),
        evaluate=jax.jit(over(trainer.evaluate)),
        split=jax.jit(over(_split_pair)),
    )


@functools.lru_cache(maxsize=32)
def _cached_programs(config: Config, vmapped: bool) -> Programs:
    return make_programs(make_algorithm(config), vmapped)


def programs_for(config: Config, vmapped: bool = False) -> Programs:
    """The programs of a config, built once per process (every seed shares them)."""
    return _cached_programs(dataclasses.replace(config, seed=0), vmapped)


def state_shape(config: Config, seeds: int | Sequence[int]):
    """The abstract checkpoint payload of a run (nothing is computed or compiled)."""
    trainer = make_algorithm(config)
    train_key, _ = run_keys(seeds)
    hp = config.hyperparams()

    def payload(key):
        return {"train_state": trainer.warmup(trainer.init(key, hp)), "eval_key": key}

    return jax.eval_shape(jax.vmap(payload) if not isinstance(seeds, int) else payload, train_key)

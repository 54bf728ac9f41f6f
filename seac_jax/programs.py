"""The jitted programs of a run, for one seed or several members vmapped, and the keys they start from.

Seed ``s`` of a several-seed run is the same computation as a run of seed ``s`` alone: its
train key and its evaluation keys are split from ``jax.random.key(s)`` the same way.
``programs_for`` builds a config's programs once per process: the seed, the traced
hyperparameters and the env's numbers are data, so another seed, another learning rate
or another mass compiles nothing new.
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
from seac_jax.members import Members, hp_axes


class Programs(NamedTuple):
    """The compiled-once functions the training loop calls."""

    init: Callable
    """(train keys, hp) -> fresh state."""
    warmup: Callable
    """(state, hp) -> state after the warm-up (donates the state)."""
    chunk: Callable
    """(state, hp, iterations) -> (state, mean metrics); donates the state."""
    evaluate: Callable
    """(state, keys, hp) -> per-task EvalMetrics."""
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


def make_programs(trainer: Trainer, vmapped: bool, hp_axes=None) -> Programs:
    """jit the trainer's functions, vmapped over a leading member axis when ``vmapped``
    (``hp_axes``: which hyperparameters differ along it, as ``jax.vmap``'s in_axes)."""
    if not vmapped:
        over = lambda f, in_axes: f  # noqa: E731
    else:
        over = lambda f, in_axes: jax.vmap(f, in_axes=in_axes)  # noqa: E731
    return Programs(
        init=jax.jit(over(trainer.init, (0, hp_axes))),
        warmup=jax.jit(over(trainer.warmup, (0, hp_axes)), donate_argnums=0),
        chunk=jax.jit(over(trainer.train_iterations, (0, hp_axes, None)), donate_argnums=0),
        evaluate=jax.jit(over(trainer.evaluate, (0, 0, hp_axes))),
        split=jax.jit(over(_split_pair, 0)),
    )


@functools.lru_cache(maxsize=32)
def _cached_programs(config: Config, swept: tuple[str, ...] | None) -> Programs:
    trainer = make_algorithm(config)
    return make_programs(trainer, False) if swept is None else make_programs(trainer, True, hp_axes(config, swept))


def programs_for(config: Config, members: Members | None = None) -> Programs:
    """The programs of a config, built once per process: every seed and every value of a
    traced field shares them; ``members`` vmaps them over several seeds and settings (only
    which fields it sweeps matters, not their values or how many members there are)."""
    return _cached_programs(config.program_key(), None if members is None else members.fields)


def state_shape(config: Config, seeds: int | Sequence[int]):
    """The abstract checkpoint payload of a run (nothing is computed or compiled)."""
    trainer = make_algorithm(config)
    train_key, _ = run_keys(seeds)
    hp = config.hyperparams()

    def payload(key):
        return {"train_state": trainer.warmup(trainer.init(key, hp), hp), "eval_key": key}

    return jax.eval_shape(jax.vmap(payload) if not isinstance(seeds, int) else payload, train_key)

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
from jax.sharding import Mesh

from seac_jax.algos import make_algorithm
from seac_jax.algos.trainer import Trainer
from seac_jax.configs import Config
from seac_jax.data_parallel import Layout, members_over_devices, mesh_over, state_shardings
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
    layout: Layout = Layout()
    """Where the programs' states and inputs live (``Layout.state``, ``Layout.replicate``)."""


def _split_pair(key):
    first, second = jax.random.split(key)
    return first, second


def run_keys(seeds: int | Sequence[int]) -> tuple[jax.Array, jax.Array]:
    """(train key, evaluation key) of one seed, or stacked ones of several."""
    if isinstance(seeds, int):
        return _split_pair(jax.random.key(seeds))
    return jax.vmap(_split_pair)(jax.vmap(jax.random.key)(np.asarray(seeds, np.uint32)))


def make_programs(trainer: Trainer, vmapped: bool, hp_axes=None, mesh: Mesh | None = None,
                  members: int | None = None) -> Programs:
    """jit the trainer's functions, vmapped over a leading member axis when ``vmapped``
    (``hp_axes``: which hyperparameters differ along it, as ``jax.vmap``'s in_axes), and
    laid out over ``mesh`` (``seac_jax.data_parallel``; ``members``: how many there are)."""
    if not vmapped:
        over = lambda f, in_axes: f  # noqa: E731
    else:
        over = lambda f, in_axes: jax.vmap(f, in_axes=in_axes)  # noqa: E731
    members = members if vmapped else None
    place = _placement(mesh, members)
    programs = Programs(
        init=jax.jit(place(over(trainer.init, (0, hp_axes)))),
        warmup=jax.jit(place(over(trainer.warmup, (0, hp_axes))), donate_argnums=0),
        chunk=jax.jit(place(over(trainer.train_iterations, (0, hp_axes, None)), first=True), donate_argnums=0),
        evaluate=jax.jit(over(trainer.evaluate, (0, 0, hp_axes))),
        split=jax.jit(over(_split_pair, 0)),
        layout=Layout(mesh, members),
    )
    if mesh is None or members_over_devices(mesh, members):
        return programs  # whole members per device: nothing inside a member is split
    return programs._replace(**{name: _under_mesh(getattr(programs, name), mesh)
                                for name in ("init", "warmup", "chunk", "evaluate")})


def _placement(mesh: Mesh | None, members: int | None) -> Callable:
    """A wrapper pinning the train state a function returns (or its first output) to its layout on ``mesh``."""
    if mesh is None:
        return lambda f, first=False: f

    def place(f, first=False):
        def placed(*args):
            out = f(*args)
            state = out[0] if first else out
            state = jax.lax.with_sharding_constraint(state, state_shardings(state, mesh, members))
            return (state, *out[1:]) if first else state

        return placed

    return place


def _under_mesh(f: Callable, mesh: Mesh) -> Callable:
    """``f`` called (and so traced) with ``mesh`` as the context, which ``spread`` reads."""

    @functools.wraps(f)
    def call(*args):
        with jax.set_mesh(mesh):
            return f(*args)

    return call


@functools.lru_cache(maxsize=32)
def _cached_programs(config: Config, swept: tuple[str, ...] | None, devices: int, members: int | None) -> Programs:
    trainer = make_algorithm(config)
    mesh = mesh_over(devices)
    if swept is None:
        return make_programs(trainer, False, mesh=mesh)
    return make_programs(trainer, True, hp_axes(config, swept), mesh, members)


def programs_for(config: Config, members: Members | None = None, devices: int = 1) -> Programs:
    """The programs of a config, built once per process: every seed and every value of a
    traced field shares them; ``members`` vmaps them over several seeds and settings (only
    which fields it sweeps matters, not their values, and how many members there are only
    to lay them out over ``devices``, the first of ``jax.devices()`` the run uses)."""
    swept = None if members is None else members.fields
    count = None if members is None or devices == 1 else len(members)
    return _cached_programs(config.program_key(), swept, devices, count)


def state_shape(config: Config, seeds: int | Sequence[int]):
    """The abstract checkpoint payload of a run (nothing is computed or compiled)."""
    trainer = make_algorithm(config)
    train_key, _ = run_keys(seeds)
    hp = config.hyperparams()

    def payload(key):
        return {"train_state": trainer.warmup(trainer.init(key, hp), hp), "eval_key": key}

    return jax.eval_shape(jax.vmap(payload) if not isinstance(seeds, int) else payload, train_key)

"""The members of a vmapped run: every seed times every setting of a sweep, on one leading
axis, and the hyperparameters they train with, stacked only where they differ.

A sweep maps field names to values (``{"alpha_energy": (0.25, 1.0, 4.0)}``); its settings
are the product of the values, in the order the fields were given. Member ``i`` is setting
``i // len(seeds)`` trained from seed ``seeds[i % len(seeds)]``. Any traced config field
(``actor_lr``, ``gamma``, ...) and any number of the env (``alpha_energy``, ``mass``,
``friction_coefficient``, ...; ``env.mass`` also works) can be swept: they enter the compiled
programs as data, so every setting shares one program.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from seac_jax.configs import Config, traced_fields
from seac_jax.env_params import NUMBER, RANGE, STATIC, EnvParams, field_names

Sweep = Mapping[str, Sequence[float]]
"""Field name -> the values it takes (a product over the fields)."""


def env_number_fields() -> tuple[str, ...]:
    """The env constants that are traced numbers (sweepable)."""
    return field_names(NUMBER)


def sweepable_fields(config: Config) -> tuple[str, ...]:
    """Every field a sweep of this config may vary: its traced fields and the env's numbers."""
    return tuple(f.name for f in traced_fields(type(config)) if f.name != "env") + env_number_fields()


def _canonical(config: Config, name: str) -> str:
    """A sweep field's name without the ``env.`` prefix; ValueError listing the valid ones."""
    bare = name.removeprefix("env.")
    if bare in sweepable_fields(config) and (bare == name or bare in env_number_fields()):
        return bare
    fields = {f.name for f in dataclasses.fields(config)} | {f"env.{f.name}" for f in dataclasses.fields(EnvParams)}
    if bare in field_names(RANGE):
        why = f"is a (low, high) range, not a number: set it for the run with --env.{bare.replace('_', '-')} LOW HIGH"
    elif name in fields or bare in field_names(STATIC):
        why = "is static (it changes the compiled program: run each value on its own)"
    else:
        why = f"is not a field of {config.algo}'s config or of the env"
    raise ValueError(f"cannot sweep {name!r}: it {why}; sweepable fields: {', '.join(sweepable_fields(config))}")


def parse_sweep(specs: Sequence[str]) -> dict[str, tuple[float, ...]]:
    """``["alpha_energy=0.25,1,4", ...]`` -> ``{"alpha_energy": (0.25, 1.0, 4.0), ...}``."""
    sweep: dict[str, tuple[float, ...]] = {}
    for text in specs:
        name, sep, values = text.partition("=")
        name = name.strip()
        if not sep or not name or not values.strip():
            raise ValueError(f"--sweep {text!r} must look like FIELD=V1,V2,... (e.g. alpha_energy=0.25,1,4)")
        if name in sweep:
            raise ValueError(f"--sweep names {name!r} twice; give all its values in one FIELD=V1,V2,...")
        parsed = []
        for value in values.split(","):
            try:
                number = float(value)
            except ValueError:
                raise ValueError(f"--sweep {name}: {value.strip()!r} is not a number (values are comma-separated numbers)") from None
            parsed.append(number)
        sweep[name] = tuple(parsed)
    return sweep


def with_setting(config: Config, setting: Mapping[str, float]) -> Config:
    """The config with a setting's values in place (env numbers go into ``config.env``)."""
    env_values = {k: v for k, v in setting.items() if k in env_number_fields()}
    rest = {k: v for k, v in setting.items() if k not in env_values}
    return dataclasses.replace(config, env=config.env.replace(**env_values), **rest)


def hp_axes(config: Config, fields: Sequence[str]):
    """``jax.vmap``'s in_axes for a config's hyperparameters: 0 for the swept fields, else None."""
    base = config.hyperparams()
    return base._replace(
        **{name: (0 if name in fields else None) for name in base._fields if name != "env"},
        # Ranges (never swept) are given None too: a prefix that maps none of their bounds.
        env=base.env.replace(**{name: (0 if name in fields else None) for name in field_names(NUMBER, RANGE)}),
    )


@dataclasses.dataclass(frozen=True)
class Members:
    """The seeds and sweep settings of a run, in member order (hashable: it keys programs)."""

    seeds: tuple[int, ...]
    """The seeds every setting is trained from."""
    sweep: tuple[tuple[str, tuple[float, ...]], ...] = ()
    """(field, values) pairs; the settings are their product."""

    @staticmethod
    def of(config: Config, seeds: Sequence[int] | None = None, sweep: Sweep | None = None) -> Members:
        """Members from seeds (default: the config's) and a sweep, checked against the config."""
        seeds = tuple(int(s) for s in (seeds if seeds is not None else [config.seed]))
        if not seeds:
            raise ValueError("seeds must name at least one seed")
        if len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds):
            raise ValueError(f"seeds={list(seeds)} must be distinct integers >= 0")
        pairs = []
        for name, values in (sweep or {}).items():
            values = tuple(values) if isinstance(values, (list, tuple, np.ndarray)) else (values,)
            if not values:
                raise ValueError(f"sweep {name!r} has no values")
            for v in values:
                if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                    raise ValueError(f"sweep {name}: value {v!r} must be a finite number")
            pairs.append((_canonical(config, name), tuple(float(v) for v in values)))
        if len({n for n, _ in pairs}) != len(pairs):
            raise ValueError(f"sweep names a field twice: {[n for n, _ in pairs]}")
        members = Members(seeds, tuple(pairs))
        for setting in members.settings:
            try:
                with_setting(config, setting).validate()
            except ValueError as err:
                raise ValueError(f"sweep setting {setting}: {err}") from None
        return members

    @property
    def fields(self) -> tuple[str, ...]:
        """The swept field names."""
        return tuple(name for name, _ in self.sweep)

    @property
    def settings(self) -> list[dict[str, float]]:
        """Every combination of the swept values ([{}] without a sweep)."""
        return [dict(zip(self.fields, combo, strict=True)) for combo in itertools.product(*(v for _, v in self.sweep))]

    def __len__(self) -> int:
        return len(self.seeds) * len(self.settings)

    def member_seeds(self) -> list[int]:
        """Each member's seed."""
        return [seed for _ in self.settings for seed in self.seeds]

    def labels(self) -> list[dict]:
        """Each member's seed and setting: ``{"seed": 0, "alpha_energy": 0.25}``."""
        return [{"seed": seed, **setting} for setting in self.settings for seed in self.seeds]

    def names(self) -> list[str]:
        """A file-name-safe name per member: ``seed0``, ``seed0-alpha_energy0.25``."""
        return ["-".join(f"{k}{v:g}" if isinstance(v, float) else f"{k}{v}" for k, v in label.items()) for label in self.labels()]

    def config(self, config: Config, i: int) -> Config:
        """The config member ``i`` trains with (its seed and setting in place)."""
        label = self.labels()[i]
        return dataclasses.replace(with_setting(config, {k: v for k, v in label.items() if k != "seed"}), seed=label["seed"])

    def hyperparams(self, config: Config):
        """(hp, in_axes): the swept leaves stacked over the members, the rest shared (axis None)."""
        base = config.hyperparams()
        axes = hp_axes(config, self.fields)
        if not self.sweep:
            return base, axes
        every = [self.config(config, i).hyperparams() for i in range(len(self))]
        hp = jax.tree.map(lambda axis, leaf, *leaves: jnp.stack(leaves) if axis == 0 else leaf,
                          axes, base, *every, is_leaf=lambda x: x is None)
        return hp, axes

    def to_json(self) -> dict:
        """The JSON form kept with checkpoints."""
        return {"seeds": list(self.seeds), "sweep": {name: list(values) for name, values in self.sweep}}

    def split(self, line: dict) -> list[dict]:
        """A log line of the whole run as one line per member, each with its seed and setting."""
        rows = []
        for i, label in enumerate(self.labels()):
            row = {"member": i, **label}
            for key, value in line.items():
                row[key] = {k: v[i] for k, v in value.items()} if isinstance(value, dict) else (
                    value[i] if isinstance(value, list) else value
                )
            rows.append(row)
        return rows

"""Training configuration: each field declared once, static or traced, and the presets table.

A config is a frozen, hashable dataclass closed over when an algorithm's functions are
built. Fields made with :func:`traced` are copied by :func:`hyperparams` into a pytree
passed into the jitted code as data, so they can be vmapped over for sweeps without
recompiling; every other field is static (shapes, counts, switches). The fields shared by
every algorithm live in :class:`CommonConfig`; :class:`SACConfig` (SEAC, SAC) and
:class:`PPOConfig` (PPO, elastic PPO) add their own. ``REGISTRY`` says what each algorithm
name stands for (trainer family, elastic or 5 Hz env, config class); presets are one table
of overrides.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.checks import (
    Check,
    finite_float,
    in_range,
    non_negative_int,
    optional,
    positive_count,
    positive_float,
    positive_int,
    widths,
)
from seac_jax.env_params import EnvParams

# The paper's fixed-rate baselines run at 5 Hz.
FIXED_RATE_DURATION = 0.2

# --------------------------------------------------------------------------- field kinds

def static(default, check: Check | None = None):
    """A field that is part of the compiled program (a shape, a count, a switch)."""
    return dataclasses.field(default=default, metadata={"traced": False, "check": check})


def traced(default, check: Check | None = None, none_means: Callable[[Any], float] | None = None):
    """A field passed into the jitted code as data; ``none_means(config)`` replaces None."""
    return dataclasses.field(default=default, metadata={"traced": True, "check": check, "none_means": none_means})


def _run_updates(config) -> int:
    """The gradient updates of a run (its step plan's, which needs this module)."""
    from seac_jax.plan import step_plan

    return step_plan(config).total_updates


def _env_problem(env) -> str | None:
    """EnvParams' own checks, the field named as env.<name>."""
    if not isinstance(env, EnvParams):
        return "must be a seac_jax.EnvParams"
    issue = env.problem()
    return None if issue is None else f"env.{issue}"


# --------------------------------------------------------------------------- configs


@dataclass(frozen=True)
class CommonConfig:
    """The fields every algorithm has (each subclass adds its ``algo`` and its own fields).

    Use :func:`preset` for an algorithm's defaults.
    """

    algo: str

    num_envs: int = static(1024, positive_int)
    """Environments stepped in parallel (vmapped)."""
    total_steps: int = static(6_000_000, positive_int)
    """Environment transitions to train for (all envs together, warm-up included); the run
    ends within one iteration of it."""
    seed: int = static(0, non_negative_int)
    """Seed of everything random in the run."""
    actor_widths: tuple[int, ...] = static((64, 64), widths)
    """Hidden widths of the policy network."""
    critic_widths: tuple[int, ...] = static((64, 64), widths)
    """Hidden widths of each Q network (SAC) or of the value network (PPO)."""
    gamma: float = traced(0.99, in_range(0.0, 1.0, high_open=True))
    """Discount per control step (or per reference_duration with time-aware discounting)."""
    lr_final_fraction: float = traced(0.05, in_range(0.0, 1.0, low_open=True))
    """Learning rates decay linearly to this fraction of their value, reached at the last of
    lr_horizon updates (1 = constant)."""
    lr_horizon: int | None = traced(None, optional(positive_count), none_means=_run_updates)
    """Gradient updates over which the learning rates decay (then held at the final
    fraction); None: the run's own, so that its last update is at the final rate."""
    reward_scale: float = traced(0.1, positive_float)
    """Rewards are multiplied by this before they enter the value targets."""
    adaptive_reward: bool = static(False)
    """MOSEAC's adaptive reward (``seac_jax.adaptive_reward``): raise the gain on the task
    reward while the trend of recent episode returns is negative; the energy weight follows."""
    reward_gain_step: float = traced(0.01, positive_float)
    """With adaptive_reward, how much a falling trend raises the task reward's gain per iteration."""
    reward_gain_max: float = traced(3.0, in_range(1.0, 1e3))
    """With adaptive_reward, the cap on the task reward's gain (it starts at 1)."""
    reward_trend_window: int = static(20, lambda v: positive_int(v) or (None if v >= 2 else "must be an integer >= 2"))
    """With adaptive_reward, the iterations (those that ended episodes) whose mean return the trend is fitted to."""
    time_aware_discount: bool = static(False)
    """Discount each transition by gamma ** (elapsed / reference_duration) (semi-MDP view)."""
    reference_duration: float = traced(FIXED_RATE_DURATION, positive_float)
    """Duration that counts as one discount step with time-aware discounting, s."""
    eval_every: int = static(102_400, positive_int)
    """Evaluate every this many transitions (rounded down to whole iterations, at least one)."""
    eval_episodes: int = static(1000, positive_int)
    """Fresh tasks per evaluation (deterministic actions, separate env batch and key)."""
    env: EnvParams = dataclasses.field(default_factory=EnvParams, metadata={"traced": True, "check": _env_problem})
    """The task's constants (``seac_jax.env_params.EnvParams``; ``--env.mass 10``): its
    numbers are traced, so they can be swept; max_steps, substeps and goal_on_path are static."""

    @property
    def elastic(self) -> bool:
        """Whether the policy chooses the duration (SEAC, elastic PPO)."""
        return spec(self.algo).elastic

    @property
    def action_dim(self) -> int:
        """Size of the action: (duration, fx, fy) elastic, (fx, fy) fixed-rate."""
        return 3 if self.elastic else 2

    def to_json(self) -> dict:
        """A JSON-ready dict of every field."""
        return dataclasses.asdict(self)

    def hyperparams(self):
        """The traced fields as a pytree of float32 scalars (attribute access by field name)."""
        values = {}
        for f in traced_fields(type(self)):
            value = getattr(self, f.name)
            if value is None:
                value = f.metadata["none_means"](self)
            values[f.name] = jax.tree.map(lambda v: jnp.asarray(v, jnp.float32), value)
        return hyperparams_type(type(self))(**values)

    def program_key(self) -> Config:
        """This config with seed 0, the loop-only fields (``LOOP_ONLY_FIELDS``: run length, evaluation
        interval) and every traced value at its default:
        what the compiled programs depend on (the rest enters them as data, or only sets how
        many times the loop calls them)."""
        values = {f.name: f.default for f in traced_fields(type(self)) if f.name != "env"}
        values |= {f.name: f.default for f in dataclasses.fields(self) if f.name in LOOP_ONLY_FIELDS}
        return dataclasses.replace(self, seed=0, env=self.env.structure(), **values)

    def validate(self) -> None:
        """Raise ValueError naming the first bad field, its value and what is allowed."""
        if self.algo not in ALGOS or spec(self.algo).config_class is not type(self):
            allowed = [name for name in ALGOS if spec(name).config_class is type(self)]
            raise ValueError(f"algo={self.algo!r} is not one of {allowed}")
        for f in dataclasses.fields(self):
            check = f.metadata.get("check")
            problem = check(getattr(self, f.name)) if check is not None else None
            if problem and f.name == "env" and isinstance(self.env, EnvParams):
                raise ValueError(problem)  # names the env field itself, not the whole EnvParams
            if problem:
                raise ValueError(f"{f.name}={getattr(self, f.name)!r} {problem}")
        self.check_relations()

    def check_relations(self) -> None:
        """Raise ValueError for values that are fine alone but not together."""

    # The step plan's inputs; each algorithm says what one iteration is.
    @property
    def steps_per_iteration(self) -> int:
        """Transitions one training iteration collects."""
        raise NotImplementedError

    @property
    def updates_per_iteration(self) -> int:
        """Gradient updates one training iteration applies."""
        raise NotImplementedError

    @property
    def warmup_iterations(self) -> int:
        """Vectorised env steps of uniform random actions before the first update."""
        return 0


@dataclass(frozen=True)
class SACConfig(CommonConfig):
    """An off-policy run (SEAC, SAC). Defaults are the ``default`` preset."""

    algo: Literal["seac", "sac"] = static("seac")
    """Algorithm: seac (elastic SAC: the policy also chooses the duration) or sac (5 Hz)."""
    batch_size: int = static(256, positive_int)
    """Transitions per gradient update."""
    buffer_size: int = static(1_048_576, positive_int)
    """Replay capacity in transitions (rounded up to a multiple of num_envs)."""
    warmup_steps: int = static(10_240, non_negative_int)
    """Transitions collected with uniform random actions over the whole action range
    before the first update (rounded up to whole vectorised steps)."""
    updates_per_step: int = static(32, positive_int)
    """Gradient updates per vectorised env step (update-to-data ratio = this / num_envs)."""
    actor_lr: float = traced(1e-3, positive_float)
    """Adam learning rate of the policy."""
    critic_lr: float = traced(1e-3, positive_float)
    """Adam learning rate of the Q networks."""
    alpha_lr: float = traced(1e-3, positive_float)
    """Adam learning rate of the log entropy temperature."""
    tau: float = traced(0.005, in_range(0.0, 1.0, low_open=True))
    """Polyak averaging rate of the target Q networks."""
    init_alpha: float = traced(0.12, positive_float)
    """Initial entropy temperature."""
    target_entropy: float | None = traced(
        None, optional(finite_float), none_means=lambda c: -float(c.action_dim)
    )
    """Target policy entropy; None means -action_dim."""

    @property
    def capacity(self) -> int:
        """Replay capacity rounded up to a multiple of num_envs."""
        return math.ceil(self.buffer_size / self.num_envs) * self.num_envs

    @property
    def steps_per_iteration(self) -> int:
        """One vectorised env step."""
        return self.num_envs

    @property
    def updates_per_iteration(self) -> int:
        """updates_per_step gradient updates."""
        return self.updates_per_step

    @property
    def warmup_iterations(self) -> int:
        """warmup_steps rounded up to whole vectorised env steps."""
        return -(-self.warmup_steps // self.num_envs)

    def check_relations(self) -> None:
        """The batch must fit in the replay buffer."""
        if self.batch_size > self.capacity:
            raise ValueError(f"batch_size={self.batch_size} exceeds the replay capacity {self.capacity}")


@dataclass(frozen=True)
class PPOConfig(CommonConfig):
    """An on-policy run (PPO, elastic PPO). Use ``preset('default', 'ppo')`` for its defaults."""

    algo: Literal["ppo", "eppo"] = static("ppo")
    """Algorithm: ppo (5 Hz) or eppo (elastic: the policy also chooses the duration)."""
    unroll_length: int = static(32, positive_int)
    """Steps per env in one rollout (rollout = num_envs * unroll_length transitions)."""
    epochs: int = static(2, positive_int)
    """Passes over each rollout."""
    minibatches: int = static(16, positive_int)
    """Shuffled minibatches per pass."""
    max_grad_norm: float = static(0.5, positive_float)
    """Global-norm gradient clipping (optax.clip_by_global_norm)."""
    normalize_obs: bool = static(True)
    """Normalise observations with running statistics kept in the train state."""
    learning_rate: float = traced(1e-3, positive_float)
    """Adam learning rate of policy and value networks."""
    gae_lambda: float = traced(0.95, in_range(0.0, 1.0))
    """GAE lambda."""
    clip_eps: float = traced(0.2, positive_float)
    """PPO ratio clipping."""
    value_clip_eps: float | None = traced(None, optional(positive_float), none_means=lambda c: math.inf)
    """Clip the value update to +-this around the rollout's values; None: no clipping."""
    value_coef: float = traced(0.5, positive_float)
    """Weight of the value loss."""
    entropy_coef: float = traced(1e-3, in_range(0.0, math.inf))
    """Weight of the entropy bonus."""

    @property
    def rollout_size(self) -> int:
        """Transitions per rollout."""
        return self.num_envs * self.unroll_length

    @property
    def steps_per_iteration(self) -> int:
        """One rollout."""
        return self.rollout_size

    @property
    def updates_per_iteration(self) -> int:
        """epochs x minibatches gradient updates."""
        return self.epochs * self.minibatches

    def check_relations(self) -> None:
        """The minibatches must split the rollout evenly."""
        if self.rollout_size % self.minibatches:
            raise ValueError(
                f"minibatches={self.minibatches} must divide the rollout size num_envs * unroll_length = {self.rollout_size}"
            )


Config = SACConfig | PPOConfig

# Static fields the programs of a run (``programs_for``) do not read: they set how many
# iterations the loop runs and after which ones it evaluates (the learning-rate horizon enters
# the programs as lr_horizon). ``make_train``'s one whole-run program does fix its iterations.
LOOP_ONLY_FIELDS = ("total_steps", "eval_every")


# --------------------------------------------------------------------------- algorithms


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


def traced_fields(cls) -> tuple[dataclasses.Field, ...]:
    """The traced fields of a config class, in declaration order."""
    return tuple(f for f in dataclasses.fields(cls) if f.metadata.get("traced"))


@functools.cache
def hyperparams_type(cls) -> type:
    """The NamedTuple (a pytree) holding a config class's traced fields."""
    fields = [(f.name, EnvParams if f.name == "env" else jax.Array) for f in traced_fields(cls)]
    return NamedTuple(cls.__name__.replace("Config", "") + "Hyperparams", fields)


# --------------------------------------------------------------------------- presets

# (preset, trainer family) -> values that differ from the dataclass defaults.
PRESETS: dict[tuple[str, str], Callable[[int], dict]] = {
    # What trains fastest on a 2-core CPU: (64, 64) nets, batch 256, lr 1e-3 decaying to
    # 5e-5, 32 updates per step of 1024 envs, 6 M transitions (~4 min).
    ("default", "sac"): lambda num_envs: {},
    # The paper's Appendix B: (256, 256), lr 2e-4, batch 256, gamma 0.99, alpha0 0.12,
    # target entropy -action_dim, buffer 1e6, 2500 uniform warm-up steps, update-to-data 1.
    ("paper", "sac"): lambda num_envs: dict(
        total_steps=3_000_000, actor_widths=(256, 256), critic_widths=(256, 256), buffer_size=1_000_000,
        warmup_steps=2500, updates_per_step=num_envs, actor_lr=2e-4, critic_lr=2e-4, alpha_lr=2e-4,
        reward_scale=1.0, lr_final_fraction=1.0,
    ),
    # PPO tuned for a 2-core CPU (see the README for measured runs). 80 M transitions: the rare
    # tasks that need a detour are learnt only as the learning rate falls, and a slower fall
    # learns them better; falling to 1% with a small trust region (ratio clipping 0.05) and
    # an entropy bonus of 0.01 learns them better still (docs/ppo_crashes.md).
    ("default", "ppo"): lambda num_envs: dict(total_steps=80_000_000, lr_final_fraction=0.01, clip_eps=0.05,
                                              entropy_coef=0.01, eval_every=2_097_152),
    # The paper gives no PPO hyperparameters: common defaults (lr 3e-4, 10 epochs of 32
    # minibatches, (256, 256) networks, constant learning rate).
    ("paper", "ppo"): lambda num_envs: dict(
        total_steps=40_000_000, eval_every=2_097_152, actor_widths=(256, 256), critic_widths=(256, 256),
        learning_rate=3e-4, lr_final_fraction=1.0, epochs=10, minibatches=32, entropy_coef=0.0, reward_scale=1.0,
    ),
}
PRESET_NAMES = ("default", "paper")
# (preset, algorithm) -> values where one algorithm's preset departs from its family's above.
ALGO_PRESETS: dict[tuple[str, str], dict] = {
    # Elastic PPO crashes mostly in its first step, on tasks whose obstacle is near the way;
    # twice the minibatches per pass (of half the size) halve the gap to SEAC there and keep
    # every seed above 99.5% success (docs/ppo_crashes.md). PPO at 5 Hz meets it without.
    ("default", "eppo"): dict(minibatches=32),
}


def preset(name: str, algo: str, **overrides) -> Config:
    """A named preset ('default' or 'paper') for any algorithm, with fields overridden."""
    if name not in PRESET_NAMES:
        raise ValueError(f"preset={name!r} is not one of {list(PRESET_NAMES)}")
    algo_spec = spec(algo)
    names = {f.name for f in dataclasses.fields(algo_spec.config_class)} - {"algo"}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"unknown config fields {unknown} for algo={algo!r}; valid ones: {sorted(names)}")
    num_envs = overrides.get("num_envs", CommonConfig.num_envs)
    values = PRESETS[(name, algo_spec.family)](num_envs) | ALGO_PRESETS.get((name, algo), {}) | overrides
    return algo_spec.config_class(algo=algo, **values)


def default_preset(algo: str = "seac", **overrides) -> Config:
    """The ``default`` preset of an algorithm (see the README for the measured runs)."""
    return preset("default", algo, **overrides)


def paper_preset(algo: str = "seac", **overrides) -> Config:
    """The ``paper`` preset of an algorithm (the paper's Appendix B for SEAC/SAC)."""
    return preset("paper", algo, **overrides)


def config_from_json(values: dict) -> Config:
    """A config from its JSON form (lists become the tuples they were)."""
    cls = spec(values["algo"]).config_class
    values = dict(values)
    if "substeps" in values:  # config.json of runs before the env constants joined the config
        values["env"] = {**values.get("env", {}), "substeps": values.pop("substeps")}
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"unknown config fields {unknown} for algo={values['algo']!r}; valid ones: {sorted(names)}")
    if isinstance(values.get("env"), dict):
        env_names = {f.name for f in dataclasses.fields(EnvParams)}
        unknown = sorted(set(values["env"]) - env_names)
        if unknown:
            raise ValueError(f"unknown env fields {unknown}; EnvParams has {sorted(env_names)}")
        values["env"] = EnvParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in values["env"].items()})
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})

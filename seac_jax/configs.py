"""Training configuration: static fields (shapes, counts) and traced hyperparameters.

``TrainConfig`` is frozen and hashable: it is closed over when the train functions are
built. The fields listed in ``TRACED_FIELDS`` are copied into a ``Hyperparams`` pytree that
is passed into the jitted code as data, so they can be vmapped over for sweeps without
recompiling.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax
from flax import struct

ALGOS = ("seac", "sac", "ppo", "eppo")
OFF_POLICY = ("seac", "sac")
# The paper's fixed-rate baselines run at 5 Hz.
FIXED_RATE_DURATION = 0.2


@struct.dataclass
class Hyperparams:
    """Traced hyperparameters of the off-policy trainer (see TrainConfig for meanings)."""

    actor_lr: jax.Array
    critic_lr: jax.Array
    alpha_lr: jax.Array
    gamma: jax.Array
    tau: jax.Array
    init_alpha: jax.Array
    target_entropy: jax.Array
    reward_scale: jax.Array
    reference_duration: jax.Array
    lr_final_fraction: jax.Array


TRACED_FIELDS = tuple(f.name for f in dataclasses.fields(Hyperparams))


class _EnvChoice:
    """What the algorithm name says about the env (shared by every config)."""

    algo: str

    @property
    def elastic(self) -> bool:
        """Whether the policy chooses the duration (SEAC, elastic PPO)."""
        return self.algo in ("seac", "eppo")

    @property
    def action_dim(self) -> int:
        """Size of the action: (duration, fx, fy) elastic, (fx, fy) fixed-rate."""
        return 3 if self.elastic else 2

    def to_json(self) -> dict:
        """A JSON-ready dict of every field."""
        return dataclasses.asdict(self)


def _check_positive_ints(config, names) -> None:
    for name in names:
        value = getattr(config, name)
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
            raise ValueError(f"{name}={value!r} must be a positive integer")


def _check_positive_floats(config, names) -> None:
    for name in names:
        value = getattr(config, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name}={value!r} must be a finite number > 0")


def _check_common(config) -> None:
    if config.algo not in ALGOS:
        raise ValueError(f"algo={config.algo!r} is not one of {ALGOS}")
    for name in ("actor_widths", "critic_widths"):
        widths = getattr(config, name)
        if len(widths) == 0 or any(w <= 0 for w in widths):
            raise ValueError(f"{name}={widths!r} must be a non-empty list of positive integers")
    if not (math.isfinite(config.gamma) and 0.0 <= config.gamma < 1.0):
        raise ValueError(f"gamma={config.gamma!r} must be in [0, 1)")
    if config.lr_final_fraction > 1.0:
        raise ValueError(f"lr_final_fraction={config.lr_final_fraction!r} must be in (0, 1]")


@dataclass(frozen=True)
class TrainConfig(_EnvChoice):
    """Everything an off-policy (SEAC/SAC) run needs. Defaults are the ``default`` preset."""

    algo: str = "seac"
    """Algorithm: seac (elastic SAC), sac (5 Hz SAC), ppo (5 Hz), eppo (elastic PPO)."""
    num_envs: int = 1024
    """Environments stepped in parallel (vmapped)."""
    total_steps: int = 6_000_000
    """Environment transitions to train for (all envs together)."""
    seed: int = 0
    """Seed of everything random in the run."""
    actor_widths: tuple[int, ...] = (64, 64)
    """Hidden widths of the policy network."""
    critic_widths: tuple[int, ...] = (64, 64)
    """Hidden widths of each Q network."""
    batch_size: int = 256
    """Transitions per gradient update."""
    buffer_size: int = 1_048_576
    """Replay capacity in transitions (rounded up to a multiple of num_envs)."""
    warmup_steps: int = 10_240
    """Transitions collected with uniform random actions over the whole action range
    before the first update."""
    updates_per_step: int = 32
    """Gradient updates per vectorised env step (update-to-data ratio = this / num_envs)."""
    actor_lr: float = 1e-3
    """Adam learning rate of the policy."""
    critic_lr: float = 1e-3
    """Adam learning rate of the Q networks."""
    alpha_lr: float = 1e-3
    """Adam learning rate of the log entropy temperature."""
    lr_final_fraction: float = 0.05
    """Learning rates decay linearly to this fraction of their value over the run (1 = constant)."""
    gamma: float = 0.99
    """Discount per control step (or per reference_duration with time-aware discounting)."""
    tau: float = 0.005
    """Polyak averaging rate of the target Q networks."""
    init_alpha: float = 0.12
    """Initial entropy temperature."""
    target_entropy: float | None = None
    """Target policy entropy; None means -action_dim."""
    reward_scale: float = 0.1
    """Rewards are multiplied by this inside the critic target."""
    time_aware_discount: bool = False
    """Discount each transition by gamma ** (elapsed / reference_duration) (semi-MDP view)."""
    reference_duration: float = FIXED_RATE_DURATION
    """Duration that counts as one discount step with time-aware discounting, s."""
    eval_every: int = 102_400
    """Evaluate every this many transitions."""
    eval_episodes: int = 1000
    """Fresh tasks per evaluation (deterministic actions, separate env batch and key)."""
    substeps: int = 5
    """Most exactly solved phases per control step of the env (see EnvParams.substeps)."""

    @property
    def capacity(self) -> int:
        """Replay capacity rounded up to a multiple of num_envs."""
        return math.ceil(self.buffer_size / self.num_envs) * self.num_envs

    def hyperparams(self) -> Hyperparams:
        """The traced part of the config."""
        values = {name: getattr(self, name) for name in TRACED_FIELDS}
        if values["target_entropy"] is None:
            values["target_entropy"] = -float(self.action_dim)
        return Hyperparams(**{k: jax.numpy.asarray(v, jax.numpy.float32) for k, v in values.items()})

    def validate(self) -> None:
        """Raise ValueError naming the first bad field, its value and what is allowed."""
        _check_positive_ints(
            self, ("num_envs", "total_steps", "batch_size", "buffer_size", "updates_per_step", "eval_every", "eval_episodes", "substeps")
        )
        if self.warmup_steps < 0:
            raise ValueError(f"warmup_steps={self.warmup_steps!r} must be >= 0")
        _check_positive_floats(
            self, ("actor_lr", "critic_lr", "alpha_lr", "tau", "init_alpha", "reward_scale", "reference_duration", "lr_final_fraction")
        )
        _check_common(self)
        if self.tau > 1.0:
            raise ValueError(f"tau={self.tau!r} must be in (0, 1]")
        if self.target_entropy is not None and not math.isfinite(self.target_entropy):
            raise ValueError(f"target_entropy={self.target_entropy!r} must be finite or None")
        if self.batch_size > self.capacity:
            raise ValueError(f"batch_size={self.batch_size} exceeds the replay capacity {self.capacity}")


def paper_preset(algo: str = "seac", **overrides) -> TrainConfig:
    """The paper's Appendix B: (256, 256), lr 2e-4, batch 256, gamma 0.99, alpha0 0.12,
    target entropy -action_dim, buffer 1e6, 2500 uniform warm-up steps, update-to-data 1."""
    num_envs = overrides.pop("num_envs", 1024)
    base = TrainConfig(
        algo=algo,
        num_envs=num_envs,
        total_steps=3_000_000,
        actor_widths=(256, 256),
        critic_widths=(256, 256),
        batch_size=256,
        buffer_size=1_000_000,
        warmup_steps=2500,
        updates_per_step=num_envs,  # update-to-data ratio 1
        actor_lr=2e-4,
        critic_lr=2e-4,
        alpha_lr=2e-4,
        gamma=0.99,
        tau=0.005,
        init_alpha=0.12,
        target_entropy=None,
        reward_scale=1.0,
        lr_final_fraction=1.0,
    )
    return dataclasses.replace(base, **overrides)


def default_preset(algo: str = "seac", **overrides) -> TrainConfig:
    """What trains fastest on a 2-core CPU: (64, 64) nets, batch 256, lr 1e-3 decaying to
    5e-5, 32 updates per step of 1024 envs (~950 updates/s), 6 M transitions (~4 min).
    See the README for the measured runs."""
    return dataclasses.replace(TrainConfig(algo=algo), **overrides)


PRESETS = {"paper": paper_preset, "default": default_preset}


@struct.dataclass
class PPOHyperparams:
    """Traced hyperparameters of PPO (see PPOConfig for meanings)."""

    learning_rate: jax.Array
    lr_final_fraction: jax.Array
    gamma: jax.Array
    gae_lambda: jax.Array
    clip_eps: jax.Array
    value_clip_eps: jax.Array
    value_coef: jax.Array
    entropy_coef: jax.Array
    reward_scale: jax.Array
    reference_duration: jax.Array


PPO_TRACED_FIELDS = tuple(f.name for f in dataclasses.fields(PPOHyperparams))


@dataclass(frozen=True)
class PPOConfig(_EnvChoice):
    """Everything a PPO or elastic-PPO run needs. Defaults are the ``default`` preset."""

    algo: str = "ppo"
    """Algorithm: ppo (5 Hz) or eppo (elastic: the policy also chooses the duration)."""
    num_envs: int = 1024
    """Environments stepped in parallel (vmapped)."""
    total_steps: int = 40_000_000
    """Environment transitions to train for (all envs together)."""
    seed: int = 0
    """Seed of everything random in the run."""
    actor_widths: tuple[int, ...] = (64, 64)
    """Hidden widths of the policy network."""
    critic_widths: tuple[int, ...] = (64, 64)
    """Hidden widths of the value network."""
    unroll_length: int = 32
    """Steps per env in one rollout (rollout = num_envs * unroll_length transitions)."""
    epochs: int = 2
    """Passes over each rollout."""
    minibatches: int = 16
    """Shuffled minibatches per pass."""
    learning_rate: float = 1e-3
    """Adam learning rate of policy and value networks."""
    lr_final_fraction: float = 0.1
    """The learning rate decays linearly to this fraction over the run (1 = constant)."""
    gamma: float = 0.99
    """Discount per control step (or per reference_duration with time-aware discounting)."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_eps: float = 0.2
    """PPO ratio clipping."""
    value_clip_eps: float | None = None
    """Clip the value update to +-this around the rollout's values; None: no clipping."""
    value_coef: float = 0.5
    """Weight of the value loss."""
    entropy_coef: float = 1e-3
    """Weight of the entropy bonus."""
    max_grad_norm: float = 0.5
    """Global-norm gradient clipping (optax.clip_by_global_norm)."""
    reward_scale: float = 0.1
    """Rewards are multiplied by this before GAE."""
    normalize_obs: bool = True
    """Normalise observations with running statistics kept in the train state."""
    time_aware_discount: bool = False
    """Discount each transition by gamma ** (elapsed / reference_duration) (semi-MDP view)."""
    reference_duration: float = FIXED_RATE_DURATION
    """Duration that counts as one discount step with time-aware discounting, s."""
    eval_every: int = 2_097_152
    """Evaluate every this many transitions."""
    eval_episodes: int = 1000
    """Fresh tasks per evaluation (deterministic actions, separate env batch and key)."""
    substeps: int = 5
    """Most exactly solved phases per control step of the env (see EnvParams.substeps)."""

    @property
    def rollout_size(self) -> int:
        """Transitions per rollout."""
        return self.num_envs * self.unroll_length

    def hyperparams(self) -> PPOHyperparams:
        """The traced part of the config."""
        values = {name: getattr(self, name) for name in PPO_TRACED_FIELDS}
        if values["value_clip_eps"] is None:
            values["value_clip_eps"] = float("inf")
        return PPOHyperparams(**{k: jax.numpy.asarray(v, jax.numpy.float32) for k, v in values.items()})

    def validate(self) -> None:
        """Raise ValueError naming the first bad field, its value and what is allowed."""
        _check_positive_ints(self, ("num_envs", "total_steps", "unroll_length", "epochs", "minibatches", "eval_every", "eval_episodes", "substeps"))
        _check_positive_floats(self, ("learning_rate", "lr_final_fraction", "clip_eps", "value_coef", "max_grad_norm", "reward_scale", "reference_duration"))
        _check_common(self)
        if not (math.isfinite(self.gae_lambda) and 0.0 <= self.gae_lambda <= 1.0):
            raise ValueError(f"gae_lambda={self.gae_lambda!r} must be in [0, 1]")
        if not (math.isfinite(self.entropy_coef) and self.entropy_coef >= 0.0):
            raise ValueError(f"entropy_coef={self.entropy_coef!r} must be a finite number >= 0")
        if self.value_clip_eps is not None and not (math.isfinite(self.value_clip_eps) and self.value_clip_eps > 0):
            raise ValueError(f"value_clip_eps={self.value_clip_eps!r} must be > 0 or None")
        if self.rollout_size % self.minibatches:
            raise ValueError(
                f"minibatches={self.minibatches} must divide the rollout size num_envs * unroll_length = {self.rollout_size}"
            )


def ppo_default_preset(algo: str = "ppo", **overrides) -> PPOConfig:
    """PPO tuned for a 2-core CPU (see the README for measured runs)."""
    return dataclasses.replace(PPOConfig(algo=algo), **overrides)


def ppo_paper_preset(algo: str = "ppo", **overrides) -> PPOConfig:
    """The paper gives no PPO hyperparameters: common defaults (lr 3e-4, 10 epochs of 32
    minibatches, (256, 256) networks, constant learning rate)."""
    base = PPOConfig(
        algo=algo, actor_widths=(256, 256), critic_widths=(256, 256), learning_rate=3e-4, lr_final_fraction=1.0,
        epochs=10, minibatches=32, entropy_coef=0.0, reward_scale=1.0,
    )
    return dataclasses.replace(base, **overrides)


PPO_PRESETS = {"paper": ppo_paper_preset, "default": ppo_default_preset}


def config_class(algo: str):
    """The config dataclass for an algorithm name."""
    if algo in OFF_POLICY:
        return TrainConfig
    if algo in ("ppo", "eppo"):
        return PPOConfig
    raise ValueError(f"algo={algo!r} is not one of {ALGOS}")


def preset(name: str, algo: str, **overrides):
    """A named preset ('paper' or 'default') for any algorithm."""
    table = PRESETS if algo in OFF_POLICY else PPO_PRESETS
    if name not in table:
        raise ValueError(f"preset={name!r} is not one of {sorted(table)}")
    return table[name](algo, **overrides)

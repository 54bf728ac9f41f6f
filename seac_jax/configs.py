"""Training configuration: static fields (shapes, counts) and traced hyperparameters.

``TrainConfig`` is frozen and hashable: it is closed over when the train functions are
built. The fields listed in ``TRACED_FIELDS`` are copied into a ``Hyperparams`` pytree that
is passed into the jitted code as data, so they can be vmapped over for sweeps without
recompiling.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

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


TRACED_FIELDS = tuple(f.name for f in dataclasses.fields(Hyperparams))


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs. Defaults are the ``default`` preset for SEAC."""

    algo: str = "seac"
    """Algorithm: seac (elastic SAC), sac (5 Hz SAC), ppo (5 Hz), eppo (elastic PPO)."""
    num_envs: int = 1024
    """Environments stepped in parallel (vmapped)."""
    total_steps: int = 2_000_000
    """Environment transitions to train for (all envs together)."""
    seed: int = 0
    """Seed of everything random in the run."""
    actor_widths: tuple[int, ...] = (128, 128)
    """Hidden widths of the policy network."""
    critic_widths: tuple[int, ...] = (128, 128)
    """Hidden widths of each Q network."""
    batch_size: int = 512
    """Transitions per gradient update."""
    buffer_size: int = 1_048_576
    """Replay capacity in transitions (rounded up to a multiple of num_envs)."""
    warmup_steps: int = 10_240
    """Transitions collected with uniform random actions over the whole action range
    before the first update."""
    updates_per_step: int = 32
    """Gradient updates per vectorised env step (update-to-data ratio = this / num_envs)."""
    actor_lr: float = 3e-4
    """Adam learning rate of the policy."""
    critic_lr: float = 3e-4
    """Adam learning rate of the Q networks."""
    alpha_lr: float = 3e-4
    """Adam learning rate of the log entropy temperature."""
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
    substeps: int = 16
    """Integration pieces per control step of the env (see EnvParams.substeps)."""

    @property
    def elastic(self) -> bool:
        """Whether the policy chooses the duration (SEAC, elastic PPO)."""
        return self.algo in ("seac", "eppo")

    @property
    def action_dim(self) -> int:
        """Size of the action: (duration, fx, fy) elastic, (fx, fy) fixed-rate."""
        return 3 if self.elastic else 2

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

    def to_json(self) -> dict:
        """A JSON-ready dict of every field."""
        return dataclasses.asdict(self)

    def validate(self) -> None:
        """Raise ValueError naming the first bad field, its value and what is allowed."""
        if self.algo not in ALGOS:
            raise ValueError(f"algo={self.algo!r} is not one of {ALGOS}")
        positive_ints = ("num_envs", "total_steps", "batch_size", "buffer_size", "updates_per_step", "eval_every", "eval_episodes", "substeps")
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or value <= 0:
                raise ValueError(f"{name}={value!r} must be a positive integer")
        if self.warmup_steps < 0:
            raise ValueError(f"warmup_steps={self.warmup_steps!r} must be >= 0")
        for name in ("actor_widths", "critic_widths"):
            widths = getattr(self, name)
            if len(widths) == 0 or any(w <= 0 for w in widths):
                raise ValueError(f"{name}={widths!r} must be a non-empty list of positive integers")
        for name in ("actor_lr", "critic_lr", "alpha_lr", "tau", "init_alpha", "reward_scale", "reference_duration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r} must be a finite number > 0")
        if not (math.isfinite(self.gamma) and 0.0 <= self.gamma < 1.0):
            raise ValueError(f"gamma={self.gamma!r} must be in [0, 1)")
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
    )
    return dataclasses.replace(base, **overrides)


def default_preset(algo: str = "seac", **overrides) -> TrainConfig:
    """What trains fastest on a 2-core CPU (see the README for the measured runs)."""
    return dataclasses.replace(TrainConfig(algo=algo), **overrides)


PRESETS = {"paper": paper_preset, "default": default_preset}

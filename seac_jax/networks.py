"""Networks shared by SAC, SEAC, PPO and elastic PPO: MLPs, a tanh-squashed Gaussian policy,
twin Q-functions and a state-value function. Each works on one observation; batch with vmap
or leading axes."""

from __future__ import annotations

from collections.abc import Sequence

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

# Bounds of the policy's log standard deviation: wide enough for near-uniform exploration,
# narrow enough that log-probs stay finite.
LOG_STD_MIN = -5.0
LOG_STD_MAX = 2.0


class MLP(nn.Module):
    """A ReLU multilayer perceptron with a linear output layer."""

    widths: Sequence[int]
    """Hidden layer widths."""
    out_dim: int
    """Size of the output."""
    out_scale: float = 1.0
    """Scale of the output layer's initialisation (small for policy heads)."""

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.widths:
            x = nn.relu(nn.Dense(width)(x))
        init = nn.initializers.variance_scaling(self.out_scale, "fan_avg", "uniform")
        return nn.Dense(self.out_dim, kernel_init=init)(x)


class GaussianPolicy(nn.Module):
    """Outputs the mean and log-std of a Gaussian that is then squashed by tanh."""

    widths: Sequence[int]
    """Hidden layer widths."""
    action_dim: int
    """Size of the action."""

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        out = MLP(self.widths, 2 * self.action_dim, out_scale=0.01)(obs)
        mean, raw_log_std = jnp.split(out, 2, axis=-1)
        # Smooth squashing into [LOG_STD_MIN, LOG_STD_MAX] keeps gradients alive at the ends.
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (jnp.tanh(raw_log_std) + 1.0)
        return mean, log_std


class TwinQ(nn.Module):
    """Two independent Q(s, a) heads (clipped double-Q)."""

    widths: Sequence[int]
    """Hidden layer widths of each head."""

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        q1 = MLP(self.widths, 1)(x)
        q2 = MLP(self.widths, 1)(x)
        return jnp.concatenate([q1, q2], axis=-1)  # (..., 2)


class ValueNet(nn.Module):
    """State value V(s) for PPO."""

    widths: Sequence[int]
    """Hidden layer widths."""

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return MLP(self.widths, 1)(obs)[..., 0]


def tanh_gaussian(mean: jax.Array, log_std: jax.Array) -> distrax.Distribution:
    """The policy distribution: a diagonal Gaussian pushed through tanh into (-1, 1)^d.

    distrax's Tanh bijector computes log|det J| = 2 (log 2 - x - softplus(-2x)) from the
    pre-squash sample, so log-probs of sampled actions are exact and stable (no atanh).
    """
    base = distrax.MultivariateNormalDiag(mean, jnp.exp(log_std))
    return distrax.Transformed(base, distrax.Block(distrax.Tanh(), ndims=1))


def sample_action(mean: jax.Array, log_std: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Reparameterised sample and its log-prob under the tanh-squashed Gaussian."""
    # distrax's sampler broadcasts (1, d) against (d,) internally; allow that rank
    # promotion inside it only, so strict promotion still guards the project's own code.
    with jax.numpy_rank_promotion("allow"):
        return tanh_gaussian(mean, log_std).sample_and_log_prob(seed=key)


def pre_tanh_log_prob(mean: jax.Array, log_std: jax.Array, pre_tanh: jax.Array) -> jax.Array:
    """Log-prob of the squashed action tanh(pre_tanh), computed from the pre-squash value.

    Same density as :func:`tanh_gaussian` but without atanh, which is infinite for float32
    samples that round to +-1.
    """
    base = jnp.sum(distrax.Normal(mean, jnp.exp(log_std)).log_prob(pre_tanh), axis=-1)
    return base - jnp.sum(distrax.Tanh().forward_log_det_jacobian(pre_tanh), axis=-1)


# The float32 just below 1: atanh of it is finite (~9.01), atanh(1) is not.
_BELOW_ONE = float(np.nextafter(np.float32(1.0), np.float32(0.0)))


def action_log_prob(mean: jax.Array, log_std: jax.Array, action: jax.Array) -> jax.Array:
    """Log-prob of a given action in [-1, 1]^d under the tanh-squashed Gaussian.

    A saturated action (exactly +-1, which float32 sampling produces) is read as the
    nearest float32 inside the open box, so the result is finite where atanh is not.
    """
    pre_tanh = jnp.arctanh(jnp.clip(action, -_BELOW_ONE, _BELOW_ONE))
    return pre_tanh_log_prob(mean, log_std, pre_tanh)


def deterministic_action(mean: jax.Array) -> jax.Array:
    """The policy's deterministic action: the squashed mean."""
    return jnp.tanh(mean)

"""Running observation statistics (mean and variance), merged batch by batch."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

# Normalised observations are clipped to this many standard deviations.
OBS_CLIP = 10.0


@struct.dataclass
class RunningStats:
    """Mean and variance of everything seen so far, per feature."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array
    """Number of samples merged (float32, so it cannot overflow at scale)."""


def stats_init(size: int) -> RunningStats:
    """Statistics of nothing: mean 0, variance 1 (so normalising is the identity)."""
    return RunningStats(jnp.zeros((size,), jnp.float32), jnp.ones((size,), jnp.float32), jnp.zeros((), jnp.float32))


def stats_update(stats: RunningStats, batch: jax.Array) -> RunningStats:
    """Merge a batch (..., size) into the statistics (Chan et al.'s parallel update)."""
    x = jnp.reshape(batch, (-1, stats.mean.shape[0]))
    n = jnp.asarray(x.shape[0], jnp.float32)
    batch_mean = jnp.mean(x, axis=0)
    batch_var = jnp.var(x, axis=0)
    total = stats.count + n
    delta = batch_mean - stats.mean
    mean = stats.mean + delta * (n / total)
    # With no prior samples the prior variance (1) carries no weight.
    m2 = stats.var * stats.count + batch_var * n + delta**2 * (stats.count * n / total)
    return RunningStats(mean, m2 / total, total)


def normalize(stats: RunningStats, obs: jax.Array) -> jax.Array:
    """(obs - mean) / std, clipped to +-OBS_CLIP."""
    # Explicit broadcast: obs may carry batch axes in front of the feature axis.
    mean = jnp.broadcast_to(stats.mean, obs.shape)
    std = jnp.broadcast_to(jnp.sqrt(stats.var + 1e-8), obs.shape)
    z = (obs - mean) / std
    return jnp.clip(z, -OBS_CLIP, OBS_CLIP)

"""Export a trained policy to one small portable file, and load it for deployment.

The file is a ``.npz`` read with ``allow_pickle=False`` (so loading can run no code): the
policy's layer weights, the observation statistics (identity for SAC/SEAC), and a JSON
header (stored as bytes) with the action mapping and the env constants. A loaded policy
acts with NumPy alone; ``jax_act`` is the same computation jitted.
"""

from __future__ import annotations

import dataclasses
import io
import json
from typing import Any

import numpy as np

from seac_jax.atomic_file import write_bytes

FORMAT = "seac_jax.policy/1"
_META_KEY = "__meta__"


def _dense_layers(actor_params: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """(kernel, bias) of the policy MLP's Dense layers, input to output."""
    mlp = actor_params["params"]["MLP_0"]
    names = sorted(mlp, key=lambda n: int(n.split("_")[-1]))
    return [(np.asarray(mlp[n]["kernel"], np.float32), np.asarray(mlp[n]["bias"], np.float32)) for n in names]


def export(train_state: Any, path: str, env_params: Any = None) -> dict:
    """Write what inference needs from a SAC/SEAC/PPO train state to ``path`` (.npz).

    The action size (3 = elastic, 2 = fixed rate) is read from the policy's output layer;
    observation statistics are taken from the state when it has them (PPO). Pass the
    ``EnvParams`` the policy was trained with if they are not the defaults; a fixed-rate
    policy is assumed to run at the paper's 0.2 s.
    """
    from seac_jax.configs import FIXED_RATE_DURATION
    from seac_jax.env import EnvParams
    from seac_jax.normalization import OBS_CLIP

    env_params = EnvParams() if env_params is None else env_params
    layers = _dense_layers(train_state.actor_params)
    action_dim = layers[-1][0].shape[1] // 2  # the head outputs mean and log-std
    stats = getattr(train_state, "obs_stats", None)
    obs_size = layers[0][0].shape[0]
    mean = np.zeros(obs_size, np.float32) if stats is None else np.asarray(stats.mean, np.float32)
    var = np.ones(obs_size, np.float32) if stats is None else np.asarray(stats.var, np.float32)
    env_constants = {
        f.name: getattr(env_params, f.name) for f in dataclasses.fields(env_params)
    }
    meta = {
        "format": FORMAT,
        "action_dim": int(action_dim),
        "elastic": action_dim == 3,
        "fixed_duration": None if action_dim == 3 else FIXED_RATE_DURATION,
        "normalize_obs": stats is not None,
        "obs_clip": OBS_CLIP,
        "layers": len(layers),
        "activation": "relu",
        "output": "action = tanh(last layer); the log-std half of the trained head is dropped",
        "env_params": {k: (float(v) if isinstance(v, float) else v) for k, v in env_constants.items()},
    }
    # Deterministic inference needs only the mean half of the output layer.
    k_last, b_last = layers[-1]
    layers[-1] = (np.ascontiguousarray(k_last[:, :action_dim]), b_last[:action_dim])
    arrays = {"obs_mean": mean, "obs_var": var}
    for i, (k, b) in enumerate(layers):
        arrays[f"layer{i}_kernel"] = k
        arrays[f"layer{i}_bias"] = b
    arrays[_META_KEY] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_bytes(path, buffer.getvalue())  # whole or not at all
    return meta


class LoadedPolicy:
    """A deployable policy: ``act(obs)`` in NumPy, ``jax_act`` jitted, plus its costs."""

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict):
        self.meta = meta
        self.layers = [(arrays[f"layer{i}_kernel"], arrays[f"layer{i}_bias"]) for i in range(meta["layers"])]
        self.obs_mean = arrays["obs_mean"]
        self.obs_std = np.sqrt(arrays["obs_var"] + 1e-8).astype(np.float32)
        self.action_dim = meta["action_dim"]
        self._jax_act = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic normalised action(s) in [-1, 1] for observation(s) (..., 11)."""
        x = np.asarray(obs, np.float32)
        if self.meta["normalize_obs"]:
            x = np.clip((x - self.obs_mean) / self.obs_std, -self.meta["obs_clip"], self.meta["obs_clip"])
        for i, (k, b) in enumerate(self.layers):
            x = x @ k + b
            if i < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        return np.tanh(x[..., : self.action_dim])

    def command(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(duration in s, force in N) that the action means for the env."""
        a = self.act(obs)
        p = self.meta["env_params"]
        if self.meta["elastic"]:
            duration = p["min_duration"] + 0.5 * (a[..., 0] + 1.0) * (p["max_duration"] - p["min_duration"])
            force = a[..., 1:3] * p["force_limit"]
        else:
            duration = np.full(a.shape[:-1], self.meta["fixed_duration"], np.float32)
            force = a[..., 0:2] * p["force_limit"]
        return duration, force

    @property
    def jax_act(self):
        """The same deterministic policy as a jitted JAX function of observation(s)."""
        if self._jax_act is None:
            import jax
            import jax.numpy as jnp

            # NumPy constants, not jnp arrays: this property may first run inside a trace,
            # and a cached jnp array created there would leak the tracer.
            layers = self.layers
            mean, std = self.obs_mean, self.obs_std
            normalize, clip, n = self.meta["normalize_obs"], self.meta["obs_clip"], self.action_dim

            def act(obs):
                x = obs
                if normalize:
                    x = jnp.clip((x - jnp.broadcast_to(mean, x.shape)) / jnp.broadcast_to(std, x.shape), -clip, clip)
                for i, (k, b) in enumerate(layers):
                    x = x @ k + jnp.broadcast_to(b, x.shape[:-1] + b.shape)
                    if i < len(layers) - 1:
                        x = jax.nn.relu(x)
                return jnp.tanh(x[..., :n])

            self._jax_act = jax.jit(act)
        return self._jax_act

    @property
    def param_bytes(self) -> int:
        """Bytes of the weights that inference uses (float32)."""
        return int(sum(k.nbytes + b.nbytes for k, b in self.layers))

    @property
    def decision_flops(self) -> int:
        """Floating-point operations of one decision: matmuls (2 per multiply-add), biases,
        ReLUs, the tanh squash (counted as 1 each) and the observation normalisation."""
        flops = 0
        for i, (k, b) in enumerate(self.layers):
            flops += 2 * k.shape[0] * k.shape[1] + b.shape[0]
            if i < len(self.layers) - 1:
                flops += b.shape[0]
        flops += self.action_dim
        if self.meta["normalize_obs"]:
            flops += 3 * self.layers[0][0].shape[0]
        return flops


def load(path: str) -> LoadedPolicy:
    """Load a policy written by :func:`export` (no pickle: loading cannot run code)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    if _META_KEY not in arrays:
        raise ValueError(f"{path} is not a seac_jax policy file (no {_META_KEY} entry)")
    meta = json.loads(arrays.pop(_META_KEY).tobytes().decode())
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path} has format {meta.get('format')!r}; this version reads {FORMAT!r}")
    return LoadedPolicy(arrays, meta)

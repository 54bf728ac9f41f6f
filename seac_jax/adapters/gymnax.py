"""A gymnax-style functional interface to the point-mass task (pure JAX; gymnax not needed).

``env = GymnaxPointMass()``; ``obs, state = env.reset(key, params)``;
``obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)``.
Everything is a pure function of its arguments: jit it, vmap it, and vmap over ``params``
(an ``EnvParams``; its float constants are traced, its static ones are not) for sweeps.

Two departures from gymnax, on purpose:

* ``step`` returns ``terminated`` (goal or crash) and ``truncated`` (time limit) apart
  rather than one ``done``, so a learner can bootstrap at the time limit; their ``or`` is
  gymnax's ``done``. gymnax 1.0 made the same change.
* The ended step's observation is kept in ``info["final_obs"]``: the auto-reset inside
  ``step`` (as gymnax does it: a new task from the step's own key where the episode ended)
  replaces the returned observation with the new task's.

``state`` is ``seac_jax.env.EnvState``; its ``key`` field is not used here (the new task comes
from the key passed to ``step``). ``step`` draws a new task every step and keeps it where
the episode ended, as gymnax does; ``seac_jax.env.auto_reset_batch`` draws only where needed.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.env import EnvParams, EnvState, PointMassEnv, observe


class Box(NamedTuple):
    """A box-shaped space, described without gymnax: bounds, shape and dtype."""

    low: float
    high: float
    shape: tuple[int, ...]
    dtype: Any

    def sample(self, key: jax.Array) -> jax.Array:
        """A uniform draw from the box."""
        return jax.random.uniform(key, self.shape, self.dtype, self.low, self.high)

    def contains(self, x: jax.Array) -> jax.Array:
        """Whether ``x`` has the box's shape and lies within its bounds (a JAX bool)."""
        x = jnp.asarray(x)
        if x.shape != self.shape:
            return jnp.asarray(False)
        return jnp.all((x >= self.low) & (x <= self.high))


class GymnaxPointMass:
    """The point-mass task with gymnax's functional ``reset``/``step``/spaces.

    Args:
        params: what ``default_params`` returns (used when a call passes none).
        fixed_duration: None for the elastic env (action (duration, fx, fy)), else every
            step lasts this long, s (action (fx, fy)).
    """

    def __init__(self, params: EnvParams | None = None, fixed_duration: float | None = None):
        self._env = PointMassEnv(EnvParams() if params is None else params, fixed_duration)

    @property
    def default_params(self) -> EnvParams:
        """The constants used when a call passes no ``params``."""
        return self._env.params

    @property
    def name(self) -> str:
        """The env's name."""
        return "PointMass" if self._env.fixed_duration is None else "PointMass5Hz"

    @property
    def num_actions(self) -> int:
        """Length of the action: 3 elastic, 2 at a fixed rate."""
        return self._env.action_size

    def _with(self, params: EnvParams | None) -> PointMassEnv:
        return self._env if params is None else self._env.with_params(params)

    def reset(self, key: jax.Array, params: EnvParams | None = None) -> tuple[jax.Array, EnvState]:
        """Start a task drawn from ``key``: (obs, state)."""
        fresh = self._with(params).reset(key)
        return fresh.obs, fresh.pipeline_state

    def step(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams | None = None
    ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, jax.Array, dict]:
        """Apply ``action``; where the episode ended, start a new task drawn from ``key``.

        Returns:
            (obs, state, reward, terminated, truncated, info): ``obs`` and ``state`` are the
            new task's where the episode ended; ``info`` holds the step's metrics,
            ``discount`` (0 only on termination) and ``final_obs`` (the step's own observation).
        """
        env = self._with(params)
        # Split as gymnax does: the second key draws the next task. The physics uses none.
        _, reset_key = jax.random.split(key)
        fresh = env.reset(reset_key)
        # The Brax state around ``state`` that env.step takes: live (done 0), zero metrics.
        live = fresh.replace(pipeline_state=state, obs=observe(env.params, state))
        nxt = env.step(live, action)
        truncated = nxt.info["truncation"] > 0.5
        ended = nxt.done > 0.5
        terminated = ended & ~truncated
        new_state = jax.tree.map(lambda a, b: jnp.where(ended, a, b), fresh.pipeline_state, nxt.pipeline_state)
        obs = jnp.where(ended, fresh.obs, nxt.obs)
        info = {
            **nxt.metrics,
            "discount": 1.0 - terminated.astype(jnp.float32),
            "final_obs": nxt.obs,
        }
        return obs, new_state, nxt.reward, terminated, truncated, info

    def observation_space(self, params: EnvParams | None = None) -> Box:
        """The 11 observation numbers, each in [-1, 1]."""
        return Box(-1.0, 1.0, (self._env.observation_size,), jnp.float32)

    def action_space(self, params: EnvParams | None = None) -> Box:
        """Normalised actions in [-1, 1]: (duration, fx, fy) elastic, (fx, fy) at a fixed rate."""
        return Box(-1.0, 1.0, (self._env.action_size,), jnp.float32)

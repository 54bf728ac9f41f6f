"""A Gymnasium ``Env`` and ``VectorEnv`` over the JAX point-mass task, NumPy in and out.

After ``import seac_jax``, ``gymnasium.make("seac_jax/PointMass-v0")`` (elastic: action
(duration, fx, fy)) and ``gymnasium.make("seac_jax/PointMass5Hz-v0")`` (every step 0.2 s:
action (fx, fy)) give ``PointMassGymEnv``; ``gymnasium.make_vec(id, num_envs=N)`` gives
``PointMassVectorEnv``. Both take ``params=EnvParams(...)`` and/or single constants
(``mass=10.0``) as kwargs. ``terminated`` is goal or crash, ``truncated`` the time limit
(``EnvParams.max_steps``), never both.

The vector env uses Gymnasium's ``AutoresetMode.SAME_STEP``: an env whose episode ended in
a step starts its next task within that step, as ``seac_jax.env.auto_reset_step`` does. That
step's observation and info are the new task's; its reward and flags are the ended step's;
the ended step's observation and info are in ``info["final_obs"]`` (a NumPy object array,
None where no episode ended) and ``info["final_info"]``, with masks ``info["_final_obs"]``
and ``info["_final_info"]``, present only on steps where some episode ended.

Each program is jitted once per action layout and static constants (``max_steps``,
``substeps``, ``goal_on_path``, the batch size): the float constants are traced, so envs
that differ only in them share one compiled program.
"""

from __future__ import annotations

import dataclasses

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from seac_jax.env import EnvParams, PointMassEnv, auto_reset_step

# Python type of each info entry (metrics of the step, per env in the vector env).
_INFO_TYPES: dict[str, type] = {
    "reached_goal": bool,
    "crashed": bool,
    "control_steps": int,
    "task_time": float,
    "elapsed": float,
}


def make_core_env(params: EnvParams | None, fixed_duration: float | None, constants: dict) -> PointMassEnv:
    """The JAX env an adapter steps: ``params`` (default ``EnvParams()``) with ``constants`` replaced."""
    params = EnvParams() if params is None else params
    names = [f.name for f in dataclasses.fields(EnvParams)]
    unknown = sorted(set(constants) - set(names))
    if unknown:
        raise ValueError(f"unknown env constants {unknown}; EnvParams has {names}")
    params = params.replace(**constants) if constants else params
    if (issue := params.problem()) is not None:
        raise ValueError(f"bad env constant: {issue}")
    return PointMassEnv(params, fixed_duration)


# One env object per action layout: the jitted programs take it as a static argument
# (hashed by identity) and the constants as a traced one, so they are reused.
_LAYOUTS: dict[float | None, PointMassEnv] = {}


def _layout(env: PointMassEnv) -> PointMassEnv:
    """The env object that stands for ``env``'s action layout in the jitted programs."""
    return _LAYOUTS.setdefault(env.fixed_duration, env)


def _reset_one(layout: PointMassEnv, params: EnvParams, key: jax.Array) -> State:
    return layout.with_params(params).reset(key)


def _step_one(layout: PointMassEnv, params: EnvParams, state: State, action: jax.Array) -> State:
    return layout.with_params(params).step(state, action)


def _reset_batch(layout: PointMassEnv, params: EnvParams, keys: jax.Array) -> State:
    return jax.vmap(layout.with_params(params).reset)(keys)


def _step_batch(layout: PointMassEnv, params: EnvParams, states: State, actions: jax.Array) -> State:
    env = layout.with_params(params)
    return jax.vmap(lambda state, action: auto_reset_step(env, state, action))(states, actions)


_RESET_ONE = jax.jit(_reset_one, static_argnums=0)
_STEP_ONE = jax.jit(_step_one, static_argnums=0)
_RESET_BATCH = jax.jit(_reset_batch, static_argnums=0)
_STEP_BATCH = jax.jit(_step_batch, static_argnums=0)


def _task_key(rng: np.random.Generator) -> jax.Array:
    """A JAX key drawn from the env's NumPy generator, so ``reset(seed=...)`` fixes the tasks."""
    return jax.random.key(int(rng.integers(0, 2**32)))


def _spaces(env: PointMassEnv) -> tuple[spaces.Box, spaces.Box]:
    """Observation and action space of one task: float32 boxes in [-1, 1]."""
    obs = spaces.Box(-1.0, 1.0, (env.observation_size,), np.float32)
    return obs, spaces.Box(-1.0, 1.0, (env.action_size,), np.float32)


def _check_options(options: dict | None) -> None:
    """Reset takes no options: refuse any rather than ignore them."""
    if options:
        raise ValueError(f"reset takes no options, got {sorted(options)}")


def _action_array(action, shape: tuple[int, ...]) -> jax.Array:
    """A float32 JAX array of exactly ``shape`` from what the caller passed."""
    action = np.asarray(action, np.float32)
    if action.shape != shape:
        raise ValueError(f"action has shape {action.shape}, expected {shape}")
    return jnp.asarray(action)


def draw_frame(params: EnvParams, pos, goal, obstacle, size: int = 256) -> np.ndarray:
    """An RGB picture (size, size, 3) uint8 of one task: obstacle red, goal green, agent blue."""
    half = float(params.world_half_size)
    centres = (np.arange(size) + 0.5) / size * 2 * half - half
    x, y = np.meshgrid(centres, -centres)  # image rows run downwards, y upwards
    frame = np.full((size, size, 3), 255, np.uint8)
    pixel = 2 * half / size  # the point agent and tiny discs stay visible
    discs = (
        (obstacle, float(params.obstacle_radius), (200, 40, 40)),
        (goal, float(params.goal_radius), (40, 160, 40)),
        (pos, 0.02 * half, (40, 60, 220)),
    )
    for centre, radius, colour in discs:
        centre = np.asarray(centre, np.float64)
        frame[(x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= max(radius, pixel) ** 2] = colour
    return frame


class PointMassGymEnv(gymnasium.Env):
    """One point-mass task as a Gymnasium ``Env`` (NumPy observations and actions).

    Args:
        params: the task's constants (default ``EnvParams()``).
        fixed_duration: None for the elastic env (action (duration, fx, fy)), else every
            step lasts this long, s (action (fx, fy)).
        render_mode: None or ``"rgb_array"`` (a NumPy picture of the world).
        **constants: single ``EnvParams`` fields to replace, e.g. ``mass=10.0``.
    """

    # 5 frames/s is the fixed-rate env's 0.2 s step; an elastic step lasts 0.01 to 1 s.
    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        params: EnvParams | None = None,
        fixed_duration: float | None = None,
        render_mode: str | None = None,
        **constants,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}; allowed: None, {self.metadata['render_modes']}")
        self.core = make_core_env(params, fixed_duration, constants)
        """The JAX env stepped (``seac_jax.env.PointMassEnv``)."""
        self.observation_space, self.action_space = _spaces(self.core)
        self.render_mode = render_mode
        self.state: State | None = None
        """The JAX state of the current task (None before the first reset)."""
        self._layout = _layout(self.core)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start a fresh task; ``seed`` reseeds the env's generator (``np_random``)."""
        super().reset(seed=seed)
        _check_options(options)
        self.state = _RESET_ONE(self._layout, self.core.params, _task_key(self.np_random))
        obs, metrics = jax.device_get((self.state.obs, self.state.metrics))
        return np.array(obs), _info(metrics)

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply one action: (obs, reward, terminated (goal or crash), truncated (time limit), info)."""
        if self.state is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        action = _action_array(action, self.action_space.shape)
        self.state = _STEP_ONE(self._layout, self.core.params, self.state, action)
        s = self.state
        obs, reward, done, truncation, metrics = jax.device_get((s.obs, s.reward, s.done, s.info["truncation"], s.metrics))
        truncated = bool(truncation > 0.5)
        return np.array(obs), float(reward), bool(done > 0.5) and not truncated, truncated, _info(metrics)

    def render(self) -> np.ndarray | None:
        """The current task as an RGB array when ``render_mode="rgb_array"``, else None."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        if self.state is None:
            raise gymnasium.error.ResetNeeded("call reset() before render()")
        ps = jax.device_get(self.state.pipeline_state)
        return draw_frame(self.core.params, ps.pos, ps.goal, ps.obstacle)


def _info(metrics: dict) -> dict:
    """The info dict of one step from the JAX metrics, as plain Python values."""
    return {name: kind(metrics[name]) for name, kind in _INFO_TYPES.items()}


def _batch_info(metrics: dict, mask: np.ndarray) -> dict:
    """Batched info in Gymnasium's vector layout: values where ``mask``, else 0, and ``_name`` masks."""
    info = {}
    for name, kind in _INFO_TYPES.items():
        info[name] = np.where(mask, np.asarray(metrics[name]), 0).astype(kind)
        info[f"_{name}"] = mask.copy()
    return info


class PointMassVectorEnv(VectorEnv):
    """``num_envs`` point-mass tasks stepped as one jitted ``jax.vmap(auto_reset_step)``.

    Autoreset mode ``AutoresetMode.SAME_STEP`` (see the module docstring for where the
    ended episodes' final observations are). Constructor arguments as ``PointMassGymEnv``'s.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        params: EnvParams | None = None,
        fixed_duration: float | None = None,
        **constants,
    ):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs={num_envs!r} must be at least 1")
        self.num_envs = int(num_envs)
        self.core = make_core_env(params, fixed_duration, constants)
        """The JAX env stepped (``seac_jax.env.PointMassEnv``)."""
        self.single_observation_space, self.single_action_space = _spaces(self.core)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.states: State | None = None
        """The batched JAX state of the current tasks (None before the first reset)."""
        self._layout = _layout(self.core)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start fresh tasks in every env; ``seed`` reseeds the generator (``np_random``)."""
        super().reset(seed=seed)
        _check_options(options)
        keys = jax.random.split(_task_key(self.np_random), self.num_envs)
        self.states = _RESET_BATCH(self._layout, self.core.params, keys)
        obs, metrics = jax.device_get((self.states.obs, self.states.metrics))
        return np.array(obs), _batch_info(metrics, np.ones(self.num_envs, bool))

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step every env, resetting those whose episode ended (same step)."""
        if self.states is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        actions = _action_array(actions, self.action_space.shape)
        self.states = _STEP_BATCH(self._layout, self.core.params, self.states, actions)
        s = self.states
        obs, reward, done, truncation, final_obs, metrics = jax.device_get(
            (s.obs, s.reward, s.done, s.info["truncation"], s.info["final_obs"], s.metrics)
        )
        ended = done > 0.5
        truncated = truncation > 0.5
        # An env that ended shows its new task's info, which is all zeros (as at reset).
        info = _batch_info(metrics, np.ones(self.num_envs, bool))
        for name in _INFO_TYPES:
            info[name][ended] = 0
        if ended.any():
            info["final_obs"] = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(ended):
                info["final_obs"][i] = np.array(final_obs[i])
            info["_final_obs"] = ended.copy()
            info["final_info"] = _batch_info(metrics, ended)
            info["_final_info"] = ended.copy()
        return np.array(obs), reward.astype(np.float64), ended & ~truncated, truncated, info

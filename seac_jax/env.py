"""The point-mass task of the SEAC paper: its constants, state, tasks, observation, reward, Brax env.

The agent is a point of mass ``m`` in a square world with one round obstacle and one
round goal. Each action is a constant force held for a duration (elastic time step,
SEAC) or for a fixed 0.2 s (the paper's 5 Hz baselines). Everything here is written
for one instance; batch it with ``jax.vmap``.

Physics, done correctly (the authors' code gets each of these wrong, see
``docs/physics.md``):

* Kinetic friction ``mu*m*g`` opposes the velocity. It can bring the body to rest but
  never reverses or starts motion; at rest the body stays put while ``|F| <= mu*m*g``.
* The speed *magnitude* never exceeds ``max_speed``.
* Walls keep the position inside the world, zero the velocity component into the
  wall, and cancel the force component pushing into a wall the body rests against.
* A crash is decided on the swept path: a fast step through the obstacle ends where
  the path first touches it.

Integration: none in the numerical sense. Constant force plus Coulomb friction and the
speed limit has a closed-form solution; a control step is a short sequence of phases,
each solved exactly up to its end or its first event (stop, speed limit, wall contact,
obstacle). That physics is ``seac_jax.physics``; the names it shares with the task
(``StepOutcome``, ``simulate_action``, ``simulate_step``, ``simulate_step_batch``,
``integrate_batch``) are re-exported here. Straight and curved motion alike match a fine
float64 integration to its own error (``docs/physics.md``). ``PointMassEnv.step`` is
written for one instance; under ``jax.vmap`` its physics runs batched
(``simulate_step`` is a ``custom_vmap``), doing the rare costly parts (event solves,
later phases) only for the bodies that need them.
"""

from __future__ import annotations

import copy

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from flax import struct

# simulate_action and integrate_batch are not used here: they are re-exported, since
# callers import the physics entry points from seac_jax.env.
from seac_jax import episode_physics
from seac_jax.env_params import EnvParams
from seac_jax.episode_physics import EpisodePhysics
from seac_jax.physics import StepOutcome, integrate_batch, simulate_action, simulate_step, simulate_step_batch  # noqa: F401
from seac_jax.physics.batched import all_batched, broadcast_unbatched, over_flagged, plain_vmap_rule, put_rows, take_rows


@struct.dataclass
class EnvState:
    """The physical state of one task, carried as ``State.pipeline_state``."""

    pos: jax.Array
    """Agent position (2,), m."""
    vel: jax.Array
    """Agent velocity (2,), m/s."""
    goal: jax.Array
    """Goal centre (2,), m."""
    obstacle: jax.Array
    """Obstacle centre (2,), m."""
    last_duration: jax.Array
    """Duration of the last control step, s (0 after reset)."""
    last_force: jax.Array
    """Force of the last control step (2,), N (0 after reset)."""
    control_steps: jax.Array
    """Control steps taken in this episode (int32)."""
    task_time: jax.Array
    """Simulated time elapsed in this episode, s."""
    key: jax.Array
    """PRNG key for the next task drawn by auto-reset."""
    episode: EpisodePhysics | None = None
    """This episode's mass, friction and force limit when they vary
    (``seac_jax.episode_physics``); None with the fixed physics of ``EnvParams``."""


def _sanitize(x: jax.Array, low, high) -> jax.Array:
    """Non-finite entries become 0, the rest are clipped to [low, high]."""
    x = jnp.asarray(x, jnp.float32)
    return jnp.clip(jnp.where(jnp.isfinite(x), x, 0.0), low, high)


# --------------------------------------------------------------------------- tasks


# Candidate layouts drawn per reset: a layout is invalid with probability ~3.3% at the
# default sizes, so all 6 fail with probability ~1e-9; then a fixed valid layout is used.
_RESET_CANDIDATES = 6


def sample_task(params: EnvParams, key: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Draw (start, goal, obstacle) uniformly in the world, subject to the spawn rules.

    Rejection sampling with a fixed number of candidates, so the cost is bounded and
    jittable: the first valid candidate is the exact conditional-uniform draw.
    """
    half = params.world_half_size
    pts = jax.random.uniform(key, (_RESET_CANDIDATES, 3, 2), jnp.float32, -half, half)
    start, goal, obstacle = pts[:, 0], pts[:, 1], pts[:, 2]
    sep = params.spawn_separation

    def far(a, b, dist):
        return jnp.sum((a - b) ** 2, axis=-1) >= dist**2

    valid = (
        far(start, obstacle, params.obstacle_radius + sep)
        & far(start, goal, params.goal_radius + sep)
        & far(goal, obstacle, params.goal_radius + params.obstacle_radius + sep)
    )
    idx = jnp.argmax(valid)
    fallback = jnp.array([[-0.5, -0.5], [0.5, 0.5], [0.0, 0.0]], jnp.float32) * half
    any_valid = jnp.any(valid)
    pick = lambda cand, fb: jnp.where(any_valid, cand[idx], fb)  # noqa: E731
    return pick(start, fallback[0]), pick(goal, fallback[1]), pick(obstacle, fallback[2])


def observe(params: EnvParams, s: EnvState) -> jax.Array:
    """The 11-number observation, each entry in [-1, 1]."""
    half = params.world_half_size
    return jnp.concatenate(
        [
            s.pos / half,
            s.obstacle / half,
            s.goal / half,
            s.vel / params.max_speed,
            jnp.reshape(s.last_duration / params.max_duration, (1,)),
            # The commanded fraction of the force limit (this episode's, if it varies).
            s.last_force / (params.force_limit if s.episode is None else s.episode.force_limit),
        ]
    )


# --------------------------------------------------------------------------- brax env


class PointMassEnv(Env):
    """The paper's point-mass task as a Brax ``Env``.

    Elastic (SEAC): action = (duration, force_x, force_y), each in [-1, 1]; the duration
    maps affinely onto [min_duration, max_duration], forces scale by ``force_limit``.
    Fixed rate (``fixed_duration=0.2``): action = (force_x, force_y), every step lasts
    ``fixed_duration`` seconds. ``step`` never resets: a finished task keeps its
    terminal state; see :func:`auto_reset_step`.
    """

    def __init__(self, params: EnvParams = EnvParams(), fixed_duration: float | None = None):  # noqa: B008
        if fixed_duration is not None:
            fd = float(fixed_duration)
            if not (params.min_duration <= fd <= params.max_duration):
                raise ValueError(
                    f"fixed_duration={fixed_duration!r} is outside the allowed range "
                    f"[{params.min_duration}, {params.max_duration}] s"
                )
            fixed_duration = fd
        self.params = params
        self.fixed_duration = fixed_duration

    def with_params(self, params: EnvParams) -> PointMassEnv:
        """The same env with other constants, which may be traced (a sweep inside jit)."""
        # The constructor's checks need concrete values, so the clone skips them.
        clone = copy.copy(self)
        clone.params = params
        return clone

    @property
    def observation_size(self) -> int:
        """Length of the observation: 11 numbers."""
        return 11

    @property
    def action_size(self) -> int:
        """3 (duration, fx, fy) elastic, 2 (fx, fy) at a fixed rate."""
        return 2 if self.fixed_duration is not None else 3

    @property
    def backend(self) -> str:
        """Name of the physics backend (Brax asks for one)."""
        return "seac_jax"

    def action_to_command(self, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Map a normalised action to (duration in s, force (2,) in N)."""
        p = self.params
        action = _sanitize(action, -1.0, 1.0)
        if self.fixed_duration is None:
            duration = p.min_duration + 0.5 * (action[0] + 1.0) * (p.max_duration - p.min_duration)
            force = action[1:3] * p.force_limit
        else:
            duration = jnp.full((), self.fixed_duration, jnp.float32)
            force = action[0:2] * p.force_limit
        return jnp.asarray(duration, jnp.float32), force

    def reset(self, rng: jax.Array) -> State:
        """Start a fresh task from ``rng``."""
        task_key, next_key = jax.random.split(rng)
        start, goal, obstacle = sample_task(self.params, task_key)
        episode = episode_physics.draw(self.params, task_key)
        s = EnvState(
            pos=start,
            vel=jnp.zeros((2,), jnp.float32),
            goal=goal,
            obstacle=obstacle,
            last_duration=jnp.zeros((), jnp.float32),
            last_force=jnp.zeros((2,), jnp.float32),
            control_steps=jnp.zeros((), jnp.int32),
            task_time=jnp.zeros((), jnp.float32),
            key=next_key,
            episode=episode,
        )
        zero = jnp.zeros((), jnp.float32)
        metrics = {
            "reached_goal": zero,
            "crashed": zero,
            "control_steps": zero,
            "task_time": zero,
            "energy": zero,
            "elapsed": zero,
        }
        obs = observe(self.params, s)
        # final_obs is kept in every state so that stepped and auto-reset states share
        # one pytree structure (lax.scan needs that); auto_reset_step fills it.
        info = {"truncation": zero, "final_obs": obs}
        return State(s, obs, zero, zero, metrics, info)

    def check_inputs(self, state: State, action) -> None:
        """ValueError/TypeError for an action or state of the wrong shape or dtype (one env's)."""
        action = jnp.asarray(action) if not hasattr(action, "shape") else action
        layout = "(duration, force_x, force_y)" if self.fixed_duration is None else "(force_x, force_y)"
        pos_shape = jnp.shape(state.pipeline_state.pos)
        if pos_shape != (2,):
            raise ValueError(
                f"env.step got a batched state (pos of shape {pos_shape}): it steps one env; "
                "for a batch use jax.vmap(env.step) (or jax.vmap(env.reset) for the states)"
            )
        if not (jnp.issubdtype(action.dtype, jnp.floating) or jnp.issubdtype(action.dtype, jnp.integer)):
            raise TypeError(f"action dtype {action.dtype} is not a real number type; actions are float32 in [-1, 1]")
        if action.shape != (self.action_size,):
            batch = " (a batch of actions? use jax.vmap(env.step))" if action.ndim > 1 else ""
            raise ValueError(f"action of shape {action.shape}: this env takes shape ({self.action_size},) = {layout}{batch}")

    def step(self, state: State, action: jax.Array) -> State:
        """Apply one action; a finished task (done == 1) is left unchanged."""
        self.check_inputs(state, action)
        s: EnvState = state.pipeline_state
        if s.episode is None:
            duration, force = self.action_to_command(action)
            out = simulate_step(self.params, s.pos, s.vel, force, duration, s.goal, s.obstacle)
        else:
            duration, force = self.with_params(episode_physics.constants(self.params, s.episode)).action_to_command(action)
            out = episode_physics.simulate_episode_step(self.params, s.episode, s.task_time, s.pos, s.vel, force,
                                                        duration, s.goal, s.obstacle)
        return self._after_step(state, duration, force, out)

    def _after_step(self, state: State, duration, force, out: StepOutcome) -> State:
        """Rewards, termination and the next state of one task from what the action did."""
        p = self.params
        s: EnvState = state.pipeline_state
        steps = s.control_steps + 1
        task_time = s.task_time + out.elapsed
        terminal = out.crashed | out.reached_goal
        truncated = (~terminal) & (steps >= p.max_steps)
        distance = jnp.sqrt(jnp.sum((out.pos - s.goal) ** 2))
        task_reward = jnp.where(
            out.reached_goal,
            p.goal_reward,
            jnp.where(out.crashed, p.crash_reward, -p.distance_penalty * distance),
        )
        reward = p.alpha_task * task_reward - p.alpha_energy * p.energy_per_step - p.alpha_time * out.elapsed
        new_s = s.replace(
            pos=out.pos,
            vel=out.vel,
            last_duration=duration,
            last_force=force,
            control_steps=steps,
            task_time=task_time,
        )
        f32 = jnp.float32
        # Start from the incoming metrics: wrappers (Brax's among them) add their own keys.
        metrics = {
            **state.metrics,
            "reached_goal": out.reached_goal.astype(f32),
            "crashed": out.crashed.astype(f32),
            "control_steps": steps.astype(f32),
            "task_time": task_time,
            "energy": steps.astype(f32) * p.energy_per_step,
            "elapsed": out.elapsed,
        }
        new = State(
            new_s,
            observe(p, new_s),
            jnp.asarray(reward, f32),
            (terminal | truncated).astype(f32),
            metrics,
            {**state.info, "truncation": truncated.astype(f32)},
        )
        # A finished task keeps its terminal state: step is a no-op once done.
        finished = state.done > 0.5
        return jax.tree.map(lambda old, nw: jnp.where(finished, old, nw), state.replace(reward=jnp.zeros_like(state.reward)), new)


def auto_reset_step(env: PointMassEnv, state: State, action: jax.Array) -> State:
    """Step, then give a finished task a fresh random task (unlike Brax's AutoResetWrapper,
    which replays the first state).

    The returned state is the new task's first state where the step finished a task;
    the transition's terminal observation stays available in ``info["final_obs"]``,
    with ``done`` and ``info["truncation"]`` describing the finished step, so learners
    can bootstrap at the time limit. ``metrics`` describe the finished step.

    Under ``jax.vmap`` it runs ``auto_reset_batch`` (the same result), which draws fresh
    tasks only for the envs that finished; with env constants that differ along the
    batch it runs the plain vmap of this one-env code.
    """

    # A custom_vmap may not close over batched values: the env's constants are an argument.
    def one_env(params, state, action):
        return _auto_reset_one(env.with_params(params), state, action)

    step = jax.custom_batching.custom_vmap(one_env)

    @step.def_vmap
    def _batched(axis_size, in_batched, params, state, action):
        if any(jax.tree.leaves(in_batched[0])):  # per-env constants: the generic path
            return plain_vmap_rule(one_env, axis_size, in_batched, params, state, action)
        state, action = broadcast_unbatched(axis_size, in_batched[1:], [state, action])
        return all_batched(auto_reset_batch(env, state, action))

    return step(env.params, state, action)


def _auto_reset_one(env: PointMassEnv, state: State, action: jax.Array) -> State:
    """``auto_reset_step`` for one env, as written (what ``jax.vmap`` of it means)."""
    # The state handed in is always live (a finished task was replaced last call), so
    # its done flag, which describes the previous transition, must not freeze it.
    nxt = env.step(state.replace(done=jnp.zeros_like(state.done)), action)
    s: EnvState = nxt.pipeline_state
    fresh = env.reset(s.key)
    finished = nxt.done > 0.5
    new_ps = jax.tree.map(lambda a, b: jnp.where(finished, a, b), fresh.pipeline_state, s)
    obs = jnp.where(finished, fresh.obs, nxt.obs)
    info = {**nxt.info, "final_obs": nxt.obs}
    # done is reported for the transition; the state itself is live again.
    return nxt.replace(pipeline_state=new_ps, obs=obs, info=info)


def auto_reset_batch(env: PointMassEnv, states: State, actions: jax.Array, max_resets: int | None = None) -> State:
    """``jax.vmap(auto_reset_step)`` over a batch, drawing fresh tasks only where needed.

    Resetting costs more than a step (rejection sampling draws 36 numbers), and under vmap
    every env pays for it every step. Here only the finished envs are reset, gathered
    ``max_resets`` at a time (default 1/32 of the batch; more passes when more finished).
    The physics is ``jax.vmap(env.step)`` (the batched physics). The result equals
    ``jax.vmap(auto_reset_step, in_axes=(None, 0, 0))`` exactly: each finished env's new
    task comes from its own key either way.
    """
    n = states.done.shape[0]
    m = max(1, n // 32) if max_resets is None else max(1, min(int(max_resets), n))
    nxt = jax.vmap(env.step)(states.replace(done=jnp.zeros_like(states.done)), actions)
    finished = nxt.done > 0.5
    ps: EnvState = nxt.pipeline_state

    def reset_rows(carry, idx):
        new_ps, obs = carry
        fresh = jax.vmap(env.reset)(take_rows(ps.key, idx))
        return put_rows((new_ps, obs), idx, (fresh.pipeline_state, fresh.obs))

    new_ps, obs = over_flagged(finished, m, reset_rows, (ps, nxt.obs))
    info = {**nxt.info, "final_obs": nxt.obs}
    return nxt.replace(pipeline_state=new_ps, obs=obs, info=info)

"""Physics that changes (``seac_jax.episode_physics``): draws stay in their ranges, the
closed forms and the float64 reference hold at the drawn constants, and across a change of
mass mid-step the motion is continuous and follows the new mass's closed form."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seac_jax.env import EnvParams, PointMassEnv, auto_reset_step, simulate_action, simulate_step
from seac_jax.episode_physics import EpisodePhysics, constants, draw

from .reference_physics import integrate
from .test_env_physics import brake, errors_against_reference, random_cases, ramp

VARIED = EnvParams(mass_range=(10.0, 30.0), friction_range=(0.1, 0.6), force_limit_range=(80.0, 120.0),
                   mass_change_range=(5.0, 40.0))
SIM = jax.jit(simulate_action)
X = np.array([1.0, 0.0])


def _episodes(params: EnvParams, count: int, seed: int = 0) -> list[EpisodePhysics]:
    keys = jax.random.split(jax.random.key(seed), count)
    return [draw(params, k) for k in keys]


@jax.jit
def _draw_many(params: EnvParams, keys: jax.Array) -> EpisodePhysics:
    """The episodes reset draws from ``keys`` (one program: the ranges are traced)."""
    return jax.vmap(lambda k: PointMassEnv(params).reset(k).pipeline_state.episode)(keys)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.5, 50.0), st.floats(0.0, 50.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.1, 5.0),
       st.integers(0, 2**31 - 1))
def test_drawn_physics_stays_within_its_ranges(mass_low, mass_span, mu_low, mu_span, within, seed):
    params = EnvParams(mass_range=(mass_low, mass_low + mass_span), friction_range=(mu_low, mu_low + mu_span),
                       force_limit_range=(50.0, 150.0), mass_change_range=(mass_low, mass_low + mass_span),
                       mass_change_within=within)
    e = _draw_many(params, jax.random.split(jax.random.key(seed), 64))
    tol = 1e-5 * (mass_low + mass_span)
    for value, (low, high) in [(e.mass, params.mass_range), (e.mass_after, params.mass_change_range),
                               (e.friction_coefficient, params.friction_range), (e.force_limit, (50.0, 150.0)),
                               (e.change_time, (0.0, within))]:
        assert float(jnp.min(value)) >= low - max(tol, 1e-6) and float(jnp.max(value)) <= high + max(tol, 1e-5)


def test_without_a_change_the_mass_stays_and_without_ranges_nothing_is_carried():
    e = draw(EnvParams(mass_range=(10.0, 30.0)), jax.random.key(3))
    assert float(e.mass_after) == float(e.mass) and np.isinf(float(e.change_time))
    assert float(e.friction_coefficient) == np.float32(EnvParams().friction_coefficient)
    assert PointMassEnv().reset(jax.random.key(3)).pipeline_state.episode is None


def test_the_tasks_drawn_are_the_same_whether_the_physics_varies_or_not():
    keys = jax.random.split(jax.random.key(7), 32)
    fixed = jax.jit(jax.vmap(PointMassEnv().reset))(keys).pipeline_state
    varied = jax.jit(jax.vmap(PointMassEnv(VARIED).reset))(keys).pipeline_state
    for name in ("pos", "goal", "obstacle", "key"):
        a, b = getattr(fixed, name), getattr(varied, name)
        if name == "key":
            a, b = jax.random.key_data(a), jax.random.key_data(b)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("episode", _episodes(VARIED, 4), ids=lambda e: f"m{float(e.mass):.1f}_mu{float(e.friction_coefficient):.2f}")
def test_closed_forms_hold_at_drawn_masses_and_frictions(episode):
    p = constants(VARIED, episode)
    friction = float(p.friction_coefficient * p.mass * p.gravity)
    for duration in np.linspace(0.01, 1.0, 12):
        for force in (0.5 * float(p.force_limit), float(p.force_limit)):  # accelerate from rest (or stay put)
            a = max(force - friction, 0.0) / float(p.mass)
            dist, speed = ramp(0.0, a, duration) if a > 0 else (0.0, 0.0)
            _check_line(p, np.array([-0.95, 0.0]), 0.0, force, duration, dist, speed)
        for speed0 in (0.5, 2.0):  # coast to rest
            dist, speed, _ = brake(speed0, friction / float(p.mass), duration)
            _check_line(p, np.array([-0.9, 0.0]), speed0, 0.0, duration, dist, speed)


def _check_line(p, start, speed0, force, duration, dist, speed):
    pos, vel = SIM(p, start, speed0 * X, force * X, duration)
    np.testing.assert_allclose(np.asarray(pos), start + dist * X, atol=1e-3)
    np.testing.assert_allclose(np.asarray(vel), speed * X, atol=1e-3)


@pytest.mark.parametrize("episode", _episodes(VARIED, 2, seed=1), ids=["a", "b"])
def test_curved_motion_matches_float64_integration_at_drawn_constants(episode):
    p = constants(VARIED, episode)
    cases = random_cases(seed=2, n=150)
    pos_err, vel_err = errors_against_reference(p, cases, integrate(p, *cases, dt=2e-5))
    assert np.median(pos_err) <= 2e-5 and pos_err.max() <= 2e-3 and vel_err.max() <= 1e-2


# --------------------------------------------------------------------------- the change of mass

CHANGE = EnvParams(mass_change_range=(5.0, 40.0))


def _state_at(params: EnvParams, episode: EpisodePhysics, pos, vel, task_time=0.0):
    """A live state with the body at ``pos`` moving at ``vel``, far from the goal and obstacle."""
    state = PointMassEnv(params).reset(jax.random.key(0))
    s = state.pipeline_state.replace(pos=jnp.asarray(pos, jnp.float32), vel=jnp.asarray(vel, jnp.float32),
                                     goal=jnp.array([0.9, 0.9]), obstacle=jnp.array([0.9, -0.9]),
                                     task_time=jnp.float32(task_time), episode=episode)
    return state.replace(pipeline_state=s)


def _action(params: EnvParams, duration: float, fx: float, fy: float = 0.0):
    frac = (duration - params.min_duration) / (params.max_duration - params.min_duration)
    return jnp.array([2.0 * frac - 1.0, fx, fy], jnp.float32)


def _change(mass, mass_after, change_time, mu=EnvParams().friction_coefficient, force_limit=100.0):
    f32 = lambda v: jnp.float32(v)  # noqa: E731
    return EpisodePhysics(f32(mass), f32(mass_after), f32(change_time), f32(mu), f32(force_limit))


@pytest.mark.parametrize("mass, mass_after, change_time, task_time", [
    (20.0, 40.0, 0.2, 0.0),  # heavier: slower acceleration after 0.2 s
    (40.0, 10.0, 0.35, 0.0),  # lighter: faster, up to the speed limit
    (20.0, 40.0, 0.9, 0.6),  # the change 0.3 s into a step that starts at 0.6 s
])
def test_a_step_across_the_change_follows_the_closed_form_with_the_new_mass(mass, mass_after, change_time, task_time):
    env, duration, force = PointMassEnv(CHANGE), 0.7, 100.0
    state = _state_at(CHANGE, _change(mass, mass_after, change_time), [-0.95, 0.0], [0.0, 0.0], task_time)
    out = jax.jit(env.step)(state, _action(CHANGE, duration, 1.0)).pipeline_state
    friction_accel = CHANGE.friction_coefficient * CHANGE.gravity
    t1 = change_time - task_time
    d1, v1 = ramp(0.0, force / mass - friction_accel, t1)
    d2, v2 = ramp(v1, force / mass_after - friction_accel, duration - t1)
    np.testing.assert_allclose(np.asarray(out.pos), [-0.95 + d1 + d2, 0.0], atol=1e-4)
    np.testing.assert_allclose(np.asarray(out.vel), [v2, 0.0], atol=1e-4)
    assert float(out.task_time) == pytest.approx(task_time + duration, abs=1e-6)


def test_a_change_after_the_step_or_before_it_leaves_one_mass_in_force():
    env = jax.jit(PointMassEnv(CHANGE).step)
    for change_time, mass_in_force in ((5.0, 20.0), (0.0, 40.0)):
        state = _state_at(CHANGE, _change(20.0, 40.0, change_time), [-0.95, 0.0], [0.5, 0.2], task_time=0.1)
        out = env(state, _action(CHANGE, 0.5, 0.8, -0.3))
        alone = jax.jit(simulate_step)(CHANGE.replace(mass=mass_in_force), state.pipeline_state.pos, state.pipeline_state.vel,
                              jnp.array([80.0, -30.0]), jnp.float32(0.5), state.pipeline_state.goal,
                              state.pipeline_state.obstacle)
        np.testing.assert_allclose(np.asarray(out.pipeline_state.pos), np.asarray(alone.pos), atol=1e-6)
        np.testing.assert_allclose(np.asarray(out.pipeline_state.vel), np.asarray(alone.vel), atol=1e-6)


def test_position_and_velocity_are_continuous_across_the_change():
    # 36 N against 35.3 N of friction at 20 kg barely moves the body; at 6 kg it speeds up.
    env, change_time, eps, fx, fy = jax.jit(PointMassEnv(CHANGE).step), 0.4, 1e-4, 0.3, 0.2
    state = _state_at(CHANGE, _change(20.0, 6.0, change_time), [-0.5, -0.5], [0.0, 0.0])
    ends = [env(state, _action(CHANGE, change_time + d, fx, fy)).pipeline_state for d in (-eps, eps)]
    # Over 2 eps the body moves at most 2 eps * max_speed and its speed changes at most
    # 2 eps * the larger of the two accelerations (force + friction over the new mass).
    accel = (np.hypot(100 * fx, 100 * fy) + CHANGE.friction_coefficient * 6.0 * CHANGE.gravity) / 6.0
    assert np.linalg.norm(np.asarray(ends[1].pos - ends[0].pos)) <= 2 * eps * CHANGE.max_speed * 1.01
    assert np.linalg.norm(np.asarray(ends[1].vel - ends[0].vel)) <= 2 * eps * accel * 1.01
    # ... while the acceleration jumps: the lighter body gains speed far faster after the change.
    late = [env(state, _action(CHANGE, change_time + d, fx, fy)).pipeline_state for d in (0.0, 0.05)]
    early = [env(state, _action(CHANGE, change_time - d, fx, fy)).pipeline_state for d in (0.05, 0.0)]
    gain = lambda pair: float(jnp.linalg.norm(pair[1].vel) - jnp.linalg.norm(pair[0].vel))  # noqa: E731
    assert gain(late) > 20 * gain(early) > 0


def test_curved_motion_across_the_change_matches_float64_integration_in_two_parts():
    cases = random_cases(seed=4, n=120)
    pos, vel, force, duration = cases
    change = 0.5 * np.asarray(duration)
    before, after = CHANGE.replace(mass=20.0), CHANGE.replace(mass=8.0)
    mid_pos, mid_vel = integrate(before, pos, vel, force, change, dt=2e-5)
    ref_pos, ref_vel = integrate(after, mid_pos, mid_vel, force, duration - change, dt=2e-5)
    env = PointMassEnv(CHANGE)

    def one(p, v, f, d, c):
        state = _state_at(CHANGE, _change(20.0, 8.0, c), p, v)
        return env.step(state, jnp.concatenate([_action(CHANGE, d, 0.0)[:1], f / 100.0])).pipeline_state

    out = jax.jit(jax.vmap(one))(*(jnp.asarray(x, jnp.float32) for x in (pos, vel, force, duration, change)))
    # Bodies the obstacle or goal stopped are not what the reference integrates: leave them out.
    free = np.abs(np.asarray(out.task_time) - np.asarray(duration)) < 1e-6
    assert free.mean() > 0.8
    pos_err = np.linalg.norm(np.asarray(out.pos)[free] - ref_pos[free], axis=1)
    vel_err = np.linalg.norm(np.asarray(out.vel)[free] - ref_vel[free], axis=1)
    assert np.median(pos_err) <= 5e-5 and pos_err.max() <= 3e-3 and vel_err.max() <= 2e-2


# --------------------------------------------------------------------------- the env around it

def test_actions_scale_onto_the_episode_force_limit_and_the_observation_keeps_their_fraction():
    params = EnvParams(force_limit_range=(50.0, 150.0))
    state = PointMassEnv(params).reset(jax.random.key(5))
    limit = float(state.pipeline_state.episode.force_limit)
    out = PointMassEnv(params).step(state, jnp.array([0.0, 0.5, -0.25]))
    np.testing.assert_allclose(np.asarray(out.pipeline_state.last_force), [0.5 * limit, -0.25 * limit], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(out.obs[9:11]), [0.5, -0.25], rtol=1e-6)


def test_varied_physics_jit_equals_eager_and_vmap_equals_a_loop():
    env = PointMassEnv(VARIED)
    keys = jax.random.split(jax.random.key(11), 4)
    actions = jax.random.uniform(jax.random.key(12), (4, 3), minval=-1.0, maxval=1.0)
    step = lambda s, a: auto_reset_step(env, s, a)  # noqa: E731
    states = jax.jit(jax.vmap(env.reset))(keys)
    batched = jax.jit(jax.vmap(step))(states, actions)
    for i in range(4):
        one = jax.tree.map(lambda x, i=i: x[i], states)
        jitted = jax.jit(step)(one, actions[i])
        eager = step(one, actions[i]) if i == 0 else jitted  # eager is slow: one env of it
        for a, b, c in zip(jax.tree.leaves(eager), jax.tree.leaves(jitted),
                           jax.tree.leaves(jax.tree.map(lambda x, i=i: x[i], batched)), strict=True):
            if jnp.issubdtype(a.dtype, jax.dtypes.prng_key):
                a, b, c = (jax.random.key_data(x) for x in (a, b, c))
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(np.asarray(b), np.asarray(c), rtol=1e-5, atol=1e-6)

"""The phase loop of one control step, for one body: each phase solved exactly to its first event.

A control step holds the force constant; the body's motion is a short sequence of
phases (``seac_jax.physics.motion``), each advanced to its end (time up, a stop, the
onset of the speed limit), a wall contact (``seac_jax.physics.walls``) or a touch of the
obstacle or goal (``seac_jax.physics.discs``), whichever comes first.
``seac_jax.physics.batched`` runs the same phases for a batch.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from seac_jax.env_params import EnvParams
from seac_jax.physics import discs, motion, walls
from seac_jax.physics.discs import NO_EVENT


# A phase with less time left than this (s) does nothing: root-solver round-off.
MIN_PHASE_TIME = 1e-6


class Piece(NamedTuple):
    """Carry of the phase loop: state of the body within one control step."""

    px: jax.Array
    py: jax.Array
    vx: jax.Array
    vy: jax.Array
    event: jax.Array
    """NO_EVENT until a crash (or, with goal_on_path, a goal touch) ends the step."""
    event_time: jax.Array
    """Time simulated so far within the step; frozen at the event time once one happens."""


def start_piece(pos, vel, duration) -> Piece:
    """The loop's carry at the start of a control step."""
    return Piece(pos[0], pos[1], vel[0], vel[1], jnp.zeros((), jnp.int32), jnp.zeros_like(duration))


def still_running(piece: Piece, duration):
    """Whether the step has time left for another phase and no event has ended it."""
    return (duration - piece.event_time > MIN_PHASE_TIME) & (piece.event == NO_EVENT)


class PhaseCore(NamedTuple):
    """The cheap part of one phase, computed for every body."""

    ph: motion.Phase
    end: motion.PhaseEnd
    end_pt: motion.PointOnPhase
    needs_events: jax.Array
    """The path may reach a wall or the obstacle (or goal): the exact event solve is needed."""
    active: jax.Array
    """The step still has time left and no event ended it."""


def phase_core(params: EnvParams, piece: Piece, force, duration, goal, obstacle, with_events: bool) -> PhaseCore:
    """Phase constants, its end, and whether anything can happen on the way (one body)."""
    half = params.world_half_size
    px, py, vx, vy = piece.px, piece.py, piece.vx, piece.vy
    fx, fy = walls.wall_held_force(px, py, force[0], force[1], half)
    time_left = jnp.maximum(duration - piece.event_time, 0.0)
    friction_accel = params.friction_coefficient * params.gravity
    ph = motion.make_phase(px, py, vx, vy, fx, fy, friction_accel, params.mass, params.max_speed)
    end = motion.phase_end(ph, time_left)
    end_pt = motion.point_on(ph, end.q)
    crosses = walls.leaves_world(ph, end.q, half, end_pt)
    if with_events:
        crosses = crosses | discs.may_touch(params, ph, end_pt, goal, obstacle)
    active = still_running(piece, duration)
    # A finished body keeps its state either way. Flagging it (a crashed body still
    # touches the obstacle) sent it, and the padding rows of a gathered pass that copy
    # it, through the costly solve in every later phase for nothing.
    return PhaseCore(ph, end, end_pt, crosses & active, active)


def phase_finish(params: EnvParams, piece: Piece, core: PhaseCore, goal, obstacle, with_events: bool, exact: bool) -> Piece:
    """Advance one body to the end of its phase or its first event.

    ``exact=False`` is the fast path for a body whose path can touch nothing
    (``core.needs_events`` False): then it gives the same result as the exact one.
    """
    half = params.world_half_size
    ph, end, end_pt = core.ph, core.end, core.end_pt
    px, py, vx, vy = piece.px, piece.py, piece.vx, piece.vy
    if exact:
        cut = walls.cut_at_wall(ph, end, end_pt, half)
        q_cut, last, piece_time, qx, qy = cut.q, cut.point, cut.time, cut.px, cut.py
    else:
        last = end_pt
        piece_time = end.time
        qx, qy = last.px, last.py
    wvx, wvy = walls.wall_velocity(qx, qy, last.vx, last.vy, half)
    # Root-solver round-off can leave the speed a hair above the limit (<1e-5 relative).
    scale = jnp.minimum(1.0, params.max_speed / jnp.maximum(jnp.sqrt(wvx * wvx + wvy * wvy), 1e-30))
    wvx, wvy = wvx * scale, wvy * scale
    qx, qy = walls.into_world(qx, qy, half)
    t_new = piece.event_time + piece_time
    event = jnp.zeros((), jnp.int32)
    if with_events and exact:
        hit = discs.first_disc_touch(params, ph, (px, py, vx, vy), piece.event_time, q_cut, last, piece_time, goal, obstacle)
        event = jnp.where(hit.found, hit.code, event)
        hit_x, hit_y = walls.into_world(hit.px, hit.py, half)
        qx = jnp.where(hit.found, hit_x, qx)
        qy = jnp.where(hit.found, hit_y, qy)
        wvx = jnp.where(hit.found, hit.vx, wvx)
        wvy = jnp.where(hit.found, hit.vy, wvy)
        t_new = jnp.where(hit.found, hit.time, t_new)
    # A finished step (no time left, or an event ended it) leaves the body as it was.
    keep = ~core.active
    return Piece(
        jnp.where(keep, px, qx),
        jnp.where(keep, py, qy),
        jnp.where(keep, vx, wvx),
        jnp.where(keep, vy, wvy),
        jnp.where(keep, piece.event, event),
        jnp.where(keep, piece.event_time, t_new),
    )


def phase(params: EnvParams, piece: Piece, force, duration, goal, obstacle, with_events: bool) -> Piece:
    """One phase of one body: the fast path, or the exact event solve where it is needed."""
    core = phase_core(params, piece, force, duration, goal, obstacle, with_events)
    fast = phase_finish(params, piece, core, goal, obstacle, with_events, exact=False)
    full = phase_finish(params, piece, core, goal, obstacle, with_events, exact=True)
    return jax.tree.map(lambda f, e: jnp.where(core.needs_events, e, f), fast, full)


def integrate(params: EnvParams, pos, vel, force, duration, goal, obstacle, with_events: bool) -> Piece:
    """Run one control step as a sequence of exactly solved phases.

    Each phase advances the body to the end of its current motion (time up, stop,
    onset of the speed limit) or to the first wall contact, whichever comes first, so
    ``params.substeps`` bounds the number of such events per step. The first touch of
    the obstacle (and, with ``goal_on_path``, the goal) along the path ends the step
    there (``seac_jax.physics.discs``).
    """
    piece = start_piece(pos, vel, duration)
    return jax.lax.fori_loop(0, params.substeps, lambda _, pc: phase(params, pc, force, duration, goal, obstacle, with_events), piece)

"""A fine float64 integration of the point-mass equations, for checking ``simulate_action``.

Same equations as ``seac_jax.env``: constant commanded force, Coulomb friction mu*m*g
against the velocity (sticking at rest while |F| <= mu*m*g), speed magnitude <= max_speed,
walls that clip the position, drop the velocity into them and cancel the force pushing
into them. Integrated with small explicit steps and an implicit friction impulse, which
converges to the true solution as ``dt`` shrinks (first order near stops and contacts).
"""

from __future__ import annotations

import numpy as np


def integrate(params, pos, vel, force, duration, dt=2e-5):
    """Vectorised over a batch: pos, vel, force (B, 2), duration (B,). Returns (pos, vel)."""
    half = float(params.world_half_size)
    mass = float(params.mass)
    friction = float(params.friction_coefficient * params.mass * params.gravity)
    vmax = float(params.max_speed)
    pos = np.array(pos, np.float64)
    vel = np.array(vel, np.float64)
    force = np.array(force, np.float64)
    duration = np.array(duration, np.float64)
    steps = np.ceil(duration / dt).astype(np.int64)
    h = duration / steps
    for i in range(int(steps.max())):
        active = (i < steps)[:, None]
        f = force.copy()
        at_hi = pos >= half
        at_lo = pos <= -half
        f = np.where((at_hi & (f > 0)) | (at_lo & (f < 0)), 0.0, f)
        v_free = vel + f / mass * h[:, None]
        impulse = friction / mass * h[:, None]
        speed_free = np.linalg.norm(v_free, axis=1, keepdims=True)
        v_new = np.where(
            speed_free <= impulse, 0.0, v_free * (1.0 - impulse / np.maximum(speed_free, 1e-300))
        )
        speed = np.linalg.norm(v_new, axis=1, keepdims=True)
        v_new = v_new * np.minimum(1.0, vmax / np.maximum(speed, 1e-300))
        p_new = pos + 0.5 * (vel + v_new) * h[:, None]
        v_new = np.where(p_new >= half, np.minimum(v_new, 0.0), v_new)
        v_new = np.where(p_new <= -half, np.maximum(v_new, 0.0), v_new)
        p_new = np.clip(p_new, -half, half)
        pos = np.where(active, p_new, pos)
        vel = np.where(active, v_new, vel)
    return pos, vel

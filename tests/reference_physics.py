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


def _moving_accel(vx, vy, fx, fy, mass, friction_accel, vmax):
    """dv/dt of a moving body (no walls): F/m - mu g v/|v|, less its part along v at the speed limit."""
    speed = np.sqrt(vx * vx + vy * vy)
    inv = 1.0 / np.maximum(speed, 1e-300)
    ux, uy = vx * inv, vy * inv
    ax, ay = fx / mass - friction_accel * ux, fy / mass - friction_accel * uy
    along = ax * ux + ay * uy
    limited = (speed >= vmax * (1.0 - 1e-9)) & (along > 0.0)
    along = np.where(limited, along, 0.0)
    return ax - along * ux, ay - along * uy


def moving_nodes(params, pos, vel, force, duration, node_dt=1e-4):
    """The path of moving bodies (no walls) in float64 at nodes node_dt apart: (t, p, v).

    Classical RK4 on m dv/dt = F - mu m g v/|v|, dp/dt = v, with the acceleration's part
    along v removed at the speed limit and the speed kept to it: smooth while the body
    moves but for a kink at the limit's onset (error ~1e-14 m without it, ~4e-6 m with
    it at node_dt = 1e-4 s, measured against halving node_dt). Vectorised over a batch:
    pos, vel, force (B, 2), duration (B,); returns t (S + 1, B), p and v (S + 1, B, 2),
    each body's nodes stopping at its duration (repeated after it).
    """
    mass = float(params.mass)
    k = float(params.friction_coefficient * params.gravity)
    vmax = float(params.max_speed)
    px, py = (np.array(pos, np.float64)[:, i] for i in (0, 1))
    vx, vy = (np.array(vel, np.float64)[:, i] for i in (0, 1))
    fx, fy = (np.array(force, np.float64)[:, i] for i in (0, 1))
    duration = np.array(duration, np.float64)
    t = np.zeros_like(duration)
    ts, ps, vs = [t], [(px, py)], [(vx, vy)]
    while np.any(t < duration):
        h = np.clip(duration - t, 0.0, node_dt)
        k1x, k1y = _moving_accel(vx, vy, fx, fy, mass, k, vmax)
        k2x, k2y = _moving_accel(vx + 0.5 * h * k1x, vy + 0.5 * h * k1y, fx, fy, mass, k, vmax)
        k3x, k3y = _moving_accel(vx + 0.5 * h * k2x, vy + 0.5 * h * k2y, fx, fy, mass, k, vmax)
        k4x, k4y = _moving_accel(vx + h * k3x, vy + h * k3y, fx, fy, mass, k, vmax)
        # dp/dt = v at the four stages: v, v + h/2 k1, v + h/2 k2, v + h k3.
        px = px + h * (vx + h / 6.0 * (k1x + k2x + k3x))
        py = py + h * (vy + h / 6.0 * (k1y + k2y + k3y))
        nx = vx + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        ny = vy + h / 6.0 * (k1y + 2 * k2y + 2 * k3y + k4y)
        scale = np.minimum(1.0, vmax / np.maximum(np.sqrt(nx * nx + ny * ny), 1e-300))
        vx, vy, t = nx * scale, ny * scale, t + h
        ts.append(t)
        ps.append((px, py))
        vs.append((vx, vy))
    stack = lambda xs: np.stack([np.stack(x, -1) for x in xs])  # noqa: E731
    return np.stack(ts), stack(ps), stack(vs)


def disc_touches(params, pos, vel, force, duration, center, radius, node_dt=1e-4, samples=10, nodes=None):
    """Where the paths of ``moving_nodes`` first touch discs (center (B, 2), radius).

    Each node interval is sampled at ``samples`` points by cubic Hermite interpolation of
    (p, v) at its ends (error < 1e-12 m), so the path is seen every node_dt / samples s.
    Only intervals that can hold the closest approach or the first entry are sampled: the
    path on an interval h long stays within h vmax / 2 of its nearer end, so an interval
    whose ends are both farther than that beyond the nearest node (or outside the disc,
    after the first node inside it) holds neither; the result is that of sampling all.
    ``nodes`` is ``moving_nodes``'s result where the caller has it already.
    Returns (clearance, touch_time, touch_pos, lowest_speed): the least distance to the
    disc minus the radius (negative: the path goes in this deep), the first time the
    path is within the disc (linear between samples; nan if never), the position there,
    and the lowest speed at a node (where the body nearly stopped, which these paths
    leave out).
    """
    t, p, v = moving_nodes(params, pos, vel, force, duration, node_dt) if nodes is None else nodes
    center = np.asarray(center, np.float64)
    radius = float(radius)
    d_node = np.hypot(p[..., 0] - center[:, 0], p[..., 1] - center[:, 1]) - radius  # (S + 1, B)
    h = t[1:] - t[:-1]
    lower = np.minimum(d_node[:-1], d_node[1:]) - 0.5 * h * float(params.max_speed) * (1.0 + 1e-6) - 1e-12
    node_min = d_node.min(axis=0)
    inside_node = d_node <= 0.0
    first_in = np.where(inside_node.any(axis=0), np.argmax(inside_node, axis=0), len(t))
    before_first_in = np.arange(len(h))[:, None] < first_in
    ii, bb = np.nonzero((h > 0.0) & ((lower <= node_min) | ((lower <= 0.0) & before_first_in)))  # ordered by ii

    s = np.arange(1, samples + 1, dtype=np.float64) / samples
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    hh = h[ii, bb][:, None, None]
    path = (h00[:, None] * p[ii, bb][:, None] + h10[:, None] * hh * v[ii, bb][:, None]
            + h01[:, None] * p[ii + 1, bb][:, None] + h11[:, None] * hh * v[ii + 1, bb][:, None])  # (M, K, 2)
    when = t[ii, bb][:, None] + s * hh[..., 0]
    d = np.linalg.norm(path - center[bb][:, None], axis=-1) - radius
    clearance = node_min.copy()
    np.minimum.at(clearance, bb, d.min(axis=1, initial=np.inf))

    touch_time = np.where(d_node[0] <= 0.0, 0.0, np.nan)
    touch_pos = np.where((d_node[0] <= 0.0)[:, None], p[0], np.nan)
    inside = d <= 0.0
    hits = np.nonzero(inside.any(axis=1))[0]
    body, first = np.unique(bb[hits], return_index=True)  # each body's earliest interval with a sample inside
    m = hits[first]
    k = np.argmax(inside[m], axis=1)
    # The sample before the first inside: the previous one, or the interval's start node.
    prev = k > 0
    d0 = np.where(prev, d[m, k - 1], d_node[ii[m], body])
    t0 = np.where(prev, when[m, k - 1], t[ii[m], body])
    p0 = np.where(prev[:, None], path[m, k - 1], p[ii[m], body])
    frac = d0 / np.maximum(d0 - d[m, k], 1e-300)
    fresh = np.isnan(touch_time[body])
    touch_time[body[fresh]] = (t0 + frac * (when[m, k] - t0))[fresh]
    touch_pos[body[fresh]] = (p0 + frac[:, None] * (path[m, k] - p0))[fresh]
    return clearance, touch_time, touch_pos, np.hypot(v[..., 0], v[..., 1]).min(axis=0)

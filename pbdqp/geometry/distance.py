"""Closed-form distances from a ball to the obstacle primitives, compiled (numba): what the compiled
controller's distance rows use (:mod:`pbdqp.control.kernels.rows`). Tested against coal's exact
distances (the Python path's).

:func:`ball_to_obstacle` returns the signed distance d (negative: the depth of penetration) from a
ball (centre c, radius r) to an obstacle given by its ``kind`` and ``params``
(:mod:`pbdqp.geometry.shapes`), and writes the unit vector n along which moving the centre increases
d fastest (∂d/∂c = nᵀ); :func:`ball_to_ball` the same between two balls.
"""

from __future__ import annotations

import numpy as np

from .shapes import CAPSULE, PLANE, SPHERE


def ball_to_obstacle_py(c0, c1, c2, r, kind, params, n):
    """The formula (plain Python; :func:`ball_to_obstacle` is its compiled form)."""
    px, py, pz = params[0], params[1], params[2]
    if kind == PLANE:  # the solid below the plane through p with normal R e_z
        n[0], n[1], n[2] = params[5], params[8], params[11]
        return (c0 - px) * n[0] + (c1 - py) * n[1] + (c2 - pz) * n[2] - r
    if kind == SPHERE or kind == CAPSULE:
        qx, qy, qz = px, py, pz
        rad = params[12]
        if kind == CAPSULE:  # the closest point of the segment p ± h R e_z
            ax, ay, az, h = params[5], params[8], params[11], params[13]
            s = (c0 - px) * ax + (c1 - py) * ay + (c2 - pz) * az
            s = min(max(s, -h), h)
            qx, qy, qz = px + s * ax, py + s * ay, pz + s * az
        return ball_to_ball(c0, c1, c2, r, qx, qy, qz, rad, n)  # the ball against the ball of radius rad at q
    # a box: the centre in the box's axes, l = Rᵀ (c − p)
    dx, dy, dz = c0 - px, c1 - py, c2 - pz
    l0 = params[3] * dx + params[6] * dy + params[9] * dz
    l1 = params[4] * dx + params[7] * dy + params[10] * dz
    l2 = params[5] * dx + params[8] * dy + params[11] * dz
    e0, e1, e2 = params[12], params[13], params[14]
    o0 = l0 - min(max(l0, -e0), e0)
    o1 = l1 - min(max(l1, -e1), e1)
    o2 = l2 - min(max(l2, -e2), e2)
    out = np.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
    if out > 0.0:  # outside: to the closest point of the box
        m0, m1, m2 = o0 / out, o1 / out, o2 / out
        dist = out
    else:  # inside: out through the nearest face
        f0, f1, f2 = e0 - abs(l0), e1 - abs(l1), e2 - abs(l2)
        m0 = m1 = m2 = 0.0
        if f0 <= f1 and f0 <= f2:
            dist, m0 = -f0, (1.0 if l0 >= 0 else -1.0)
        elif f1 <= f2:
            dist, m1 = -f1, (1.0 if l1 >= 0 else -1.0)
        else:
            dist, m2 = -f2, (1.0 if l2 >= 0 else -1.0)
    n[0] = params[3] * m0 + params[4] * m1 + params[5] * m2  # back to the world: R m
    n[1] = params[6] * m0 + params[7] * m1 + params[8] * m2
    n[2] = params[9] * m0 + params[10] * m1 + params[11] * m2
    return dist - r


def ball_to_ball_py(a0, a1, a2, ra, b0, b1, b2, rb, n):
    """The signed distance between two balls (centres a, b; radii ra, rb) and the unit vector n
    from b to a (∂d/∂a = nᵀ; +e_z when the centres coincide). Plain Python; :func:`ball_to_ball`
    is its compiled form."""
    dx, dy, dz = a0 - b0, a1 - b1, a2 - b2
    dist = np.sqrt(dx * dx + dy * dy + dz * dz)
    if dist > 0.0:
        n[0], n[1], n[2] = dx / dist, dy / dist, dz / dist
    else:
        n[0], n[1], n[2] = 0.0, 0.0, 1.0
    return dist - ra - rb


try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    ball_to_obstacle, ball_to_ball = ball_to_obstacle_py, ball_to_ball_py
else:
    ball_to_obstacle = njit(cache=True, error_model="numpy")(ball_to_obstacle_py)
    ball_to_ball = njit(cache=True, error_model="numpy")(ball_to_ball_py)

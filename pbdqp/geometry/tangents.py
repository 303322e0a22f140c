"""The way round a convex obstacle, compiled (numba): the direction along the obstacle's surface
that the sliding step (:mod:`pbdqp.kinematics.sliding`) pushes a blocked ball in, when the task
pulls the ball straight into the obstacle (the saddle point of a modulated dynamical system,
Khansari-Zadeh & Billard, Autonomous Robots 2012, where the task's own motion has no tangential
part to follow).

:func:`way_round` writes a unit vector t orthogonal to the obstacle's normal n at the ball (the n
of :func:`pbdqp.geometry.distance.ball_to_obstacle`) and returns True, or returns False where a
ball cannot go round (a plane: a half-space has no edge).

- A box: each of its six axis directions ±R e_i, projected on the plane orthogonal to n (those at
  least 0.3 long after the projection: not along the normal), is scored by how far the ball's
  nearest point of the box lies from the box's edge that way (metres), less ``ALIGNMENT`` metres
  times the direction's cosine with the task's desired motion v of the ball: the nearest edge,
  on the side the task pulls to when it pulls one way (over the top of a wall across the path
  rather than round its far ends; forward along the top once over it, not back).
- A sphere or a capsule: the tangential part of v; where v has none (aimed at the centre), the
  tangential part of the world's +z, else of +x (a round obstacle has no nearer side).
"""

from __future__ import annotations

import numpy as np

from .shapes import BOX, CAPSULE, SPHERE

#: metres of edge distance one unit of cosine with the desired motion is worth (see the module docstring)
ALIGNMENT = 0.2

#: the least length of an axis direction projected on the tangent plane (module docstring)
LEAST_PROJECTION = 0.3


def _tangential(a0, a1, a2, n, t) -> float:
    """t ← a − (a·n) n, returns its length."""
    s = a0 * n[0] + a1 * n[1] + a2 * n[2]
    t[0], t[1], t[2] = a0 - s * n[0], a1 - s * n[1], a2 - s * n[2]
    return np.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])


def way_round_py(c0, c1, c2, kind, params, n, v, t) -> bool:
    """The formula (plain Python; :func:`way_round` is its compiled form): c the ball's centre
    (metres, world), ``kind`` and ``params`` the obstacle (:mod:`pbdqp.geometry.shapes`), n (3,) the
    unit normal at the ball, v (3,) the task's desired motion of the ball; t (3,) ← the direction."""
    if kind == SPHERE or kind == CAPSULE:
        length = _tangential(v[0], v[1], v[2], n, t)
        if length <= 1e-9 * (np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + 1e-300):
            length = _tangential(0.0, 0.0, 1.0, n, t)
            if length < LEAST_PROJECTION:
                length = _tangential(1.0, 0.0, 0.0, n, t)
        t[0], t[1], t[2] = t[0] / length, t[1] / length, t[2] / length
        return True
    if kind != BOX:
        return False
    dx, dy, dz = c0 - params[0], c1 - params[1], c2 - params[2]
    speed = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    best = np.inf
    b0 = b1 = b2 = 0.0
    for i in range(3):
        # the nearest point's coordinate along the box's axis i (R's column i), clamped to the box
        r0, r1, r2 = params[3 + i], params[6 + i], params[9 + i]
        e = params[12 + i]
        li = min(max(r0 * dx + r1 * dy + r2 * dz, -e), e)
        for sign in (1.0, -1.0):
            length = _tangential(sign * r0, sign * r1, sign * r2, n, t)
            if length < LEAST_PROJECTION:
                continue
            cosine = (t[0] * v[0] + t[1] * v[1] + t[2] * v[2]) / (length * speed) if speed > 0.0 else 0.0
            score = e - sign * li - ALIGNMENT * cosine
            if score < best:
                best = score
                b0, b1, b2 = t[0] / length, t[1] / length, t[2] / length
    if best == np.inf:
        return False
    t[0], t[1], t[2] = b0, b1, b2
    return True


try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    way_round = way_round_py
else:
    _tangential = njit(cache=True, error_model="numpy")(_tangential)
    way_round = njit(cache=True, error_model="numpy")(way_round_py)

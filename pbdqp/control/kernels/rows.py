"""The constraints of a compiled step: the built-in constraints as arrays (through their public
protocol), and the rows G u ≤ h they give at a posture, written in place (numba)."""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled
from ...kinematics.compiled import kernel_array
from ...qp.constraints import ROUNDOFF

if compiled.available():
    from numba import njit

    from ...geometry.distance import ball_to_obstacle
    from ...kinematics.compiled import add_point_gradient, points_on_joints

    @njit(cache=True, error_model="numpy")
    def write_distance_row(grad, S, lag, gap, G, h, m):
        """Row m of G u ≤ h from a distance's gradient grad = ∂d/∂θ (n,): G[m] = −gradᵀ S and, in a
        controller step, h[m] = max(gap, grad · lag) (gap = d − margin; a posture within the margin
        holds the last command, going no deeper: :meth:`pbdqp.qp.Collisions.inequalities`)."""
        for a in range(S.shape[1]):
            s = 0.0
            for i in range(grad.shape[0]):
                s += grad[i] * S[i, a]
            G[m, a] = -s
        s = 0.0
        for i in range(lag.shape[0]):
            s += grad[i] * lag[i]
        h[m] = max(gap, s)

    @njit(cache=True, error_model="numpy")
    def distance_count(body_start, obstacle_pairs, self_pairs):
        """The most rows :func:`distance_rows` can write: a ball per obstacle pair, a pair of balls per self pair."""
        m = 0
        for q in range(obstacle_pairs.shape[0]):
            m += body_start[obstacle_pairs[q, 0] + 1] - body_start[obstacle_pairs[q, 0]]
        for q in range(self_pairs.shape[0]):
            A, B = self_pairs[q, 0], self_pairs[q, 1]
            m += (body_start[A + 1] - body_start[A]) * (body_start[B + 1] - body_start[B])
        return m

    @njit(cache=True, error_model="numpy")
    def distance_rows(R, p, parent, axis, revolute, column, S, ball_joint, ball_centre, ball_radius, body_start, body_joint,
                      body_centre, body_radius, obstacle_pairs, kinds, params, self_pairs, limits, lag, centres, bounds, grad, nrm,
                      G, h, m):
        """The distance rows −(∂d/∂θ) S u ≤ d − margin from row m on, one per distance closer than the
        activation distance (limits = (margin, activation)): each ball of a body against an obstacle
        (:func:`pbdqp.geometry.distance.ball_to_obstacle`) and each pair of balls of two bodies,
        ∂d/∂θ = nᵀ(J_a − J_b) at the balls' centres (:func:`add_point_gradient`). R, p: the joint
        frames at θ; a pair whose bounding balls (body_joint, body_centre, body_radius: one ball about
        a body's balls) are farther apart than the activation distance is skipped (none of its
        balls could give a row); lag (n,) θ less the last command: a row's bound is never below (∂d/∂θ)·lag (the last
        command held stays feasible: :meth:`pbdqp.qp.Collisions.inequalities`); centres (B, 3),
        grad (n,), nrm (3,), bounds (n_bodies, 3) work arrays. Returns the row count."""
        if ball_joint.shape[0] == 0:
            return m
        points_on_joints(R, p, ball_joint, ball_centre, centres)
        points_on_joints(R, p, body_joint, body_centre, bounds)
        margin, activation = limits[0], limits[1]
        for q in range(obstacle_pairs.shape[0]):
            body, ob = obstacle_pairs[q, 0], obstacle_pairs[q, 1]
            if ball_to_obstacle(bounds[body, 0], bounds[body, 1], bounds[body, 2], body_radius[body], kinds[ob], params[ob], nrm) > activation:
                continue
            for b in range(body_start[body], body_start[body + 1]):
                d = ball_to_obstacle(centres[b, 0], centres[b, 1], centres[b, 2], ball_radius[b], kinds[ob], params[ob], nrm)
                if d > activation:
                    continue
                grad[:] = 0.0
                add_point_gradient(ball_joint[b], centres[b], nrm, 1.0, R, p, parent, axis, revolute, column, grad)
                write_distance_row(grad, S, lag, d - margin, G, h, m)
                m += 1
        for q in range(self_pairs.shape[0]):
            A, B = self_pairs[q, 0], self_pairs[q, 1]
            dx = bounds[A, 0] - bounds[B, 0]
            dy = bounds[A, 1] - bounds[B, 1]
            dz = bounds[A, 2] - bounds[B, 2]
            if np.sqrt(dx * dx + dy * dy + dz * dz) - body_radius[A] - body_radius[B] > activation:
                continue
            for ia in range(body_start[A], body_start[A + 1]):
                for ib in range(body_start[B], body_start[B + 1]):
                    dx = centres[ia, 0] - centres[ib, 0]
                    dy = centres[ia, 1] - centres[ib, 1]
                    dz = centres[ia, 2] - centres[ib, 2]
                    dist = np.sqrt(dx * dx + dy * dy + dz * dz)
                    d = dist - ball_radius[ia] - ball_radius[ib]
                    if d > activation:
                        continue
                    if dist > 0.0:
                        nrm[0], nrm[1], nrm[2] = dx / dist, dy / dist, dz / dist
                    else:
                        nrm[0], nrm[1], nrm[2] = 0.0, 0.0, 1.0
                    grad[:] = 0.0
                    add_point_gradient(ball_joint[ia], centres[ia], nrm, 1.0, R, p, parent, axis, revolute, column, grad)
                    add_point_gradient(ball_joint[ib], centres[ib], nrm, -1.0, R, p, parent, axis, revolute, column, grad)
                    write_distance_row(grad, S, lag, d - margin, G, h, m)
                    m += 1
        return m

    @njit(cache=True, error_model="numpy")
    def row_count(lo, hi, vel, acc, C, Gf):
        """The number of rows :func:`fill_rows` writes for these constraint arrays."""
        m = C.shape[0] + Gf.shape[0]
        for i in range(lo.shape[0]):
            rate = vel[i] < 1e10 or acc[i] < 1e10
            m += (hi[i] < 1e10 or rate) + (lo[i] > -1e10 or rate)
        return m

    @njit(cache=True, error_model="numpy")
    def fill_rows(th, x, S, JS, lo, hi, vel, acc, v, lag, dt, C, dh, Gf, hf, G, h):
        """The rows G u ≤ h of the built-in constraints at θ, the same feasible set as their
        ``inequalities``: posture bounds lo ≤ θ + S u ≤ hi, step bounds on the command's velocity
        (S u + lag) / dt (lag: θ less the last command, 0 in a rollout): |·| ≤ vel and, after the last
        command's velocity v, within [min(v − acc dt, 0) − ROUNDOFF, max(v + acc dt, 0) + ROUNDOFF];
        hand rows C (x + J̃ S u) ≤ d, fixed rows Gf u ≤ hf; an infinite bound (beyond 1e10) gives no
        row. The posture and step bounds of a joint share its row S_i u (one row per side, its bound
        the tighter of the two), so the QP is no larger than with joint limits alone. Returns the row
        count."""
        n, nu, nh3 = lo.shape[0], S.shape[1], x.shape[0]
        m = 0
        for i in range(n):
            up, down = np.inf, np.inf  # S_i u ≤ up, −S_i u ≤ down
            if hi[i] < 1e10:
                up = hi[i] - th[i]
            if lo[i] > -1e10:
                down = th[i] - lo[i]
            if vel[i] < 1e10 or acc[i] < 1e10:
                step_up = vel[i] * dt if vel[i] < 1e10 else np.inf
                step_down = step_up
                if acc[i] < 1e10:
                    step_up = min(step_up, (max(v[i] + acc[i] * dt, 0.0) + ROUNDOFF) * dt)
                    step_down = min(step_down, (max(acc[i] * dt - v[i], 0.0) + ROUNDOFF) * dt)
                up = min(up, step_up - lag[i])
                down = min(down, step_down + lag[i])
            if up < np.inf:
                for a in range(nu):
                    G[m, a] = S[i, a]
                h[m] = up
                m += 1
            if down < np.inf:
                for a in range(nu):
                    G[m, a] = -S[i, a]
                h[m] = down
                m += 1
        for r_ in range(C.shape[0]):
            s = dh[r_]
            for c in range(nh3):
                s -= C[r_, c] * x[c]
            h[m] = s
            for a in range(nu):
                s = 0.0
                for c in range(nh3):
                    s += C[r_, c] * JS[c, a]
                G[m, a] = s
            m += 1
        for r_ in range(Gf.shape[0]):
            for a in range(nu):
                G[m, a] = Gf[r_, a]
            h[m] = hf[r_]
            m += 1
        return m


def no_distances():
    """The distance arrays of :func:`distance_rows` without any pair."""
    return (np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros(1, dtype=np.int64),
            np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2), dtype=np.int64),
            np.zeros(0, dtype=np.int64), np.zeros((0, 15)), np.zeros((0, 2), dtype=np.int64), np.array([0.0, np.inf]))


def constraint_parts(constraints, robot, n_u: int):
    """What each constraint gives through the public protocol (``posture_bounds``, ``step_bounds``,
    ``acceleration_bounds``, ``hand_rows``, ``fixed_rows``, ``distance_model``): a list of (kind,
    value) in the constraints' order, kind one of "posture", "step", "acceleration", "hand",
    "fixed", "distance"; None when one of them gives none (or more than one) of these, or two give
    distance models: they then need the Python path."""
    parts, distances = [], 0
    for c in constraints:
        found = [("posture", c.posture_bounds(robot)), ("step", c.step_bounds(robot)), ("acceleration", c.acceleration_bounds(robot)),
                 ("hand", c.hand_rows(robot)), ("fixed", c.fixed_rows(n_u)), ("distance", c.distance_model(robot))]
        found = [(kind, value) for kind, value in found if value is not None]
        if len(found) != 1:
            return None
        distances += found[0][0] == "distance"
        if distances > 1:
            return None
        parts.append(found[0])
    return parts


def constraint_arrays(constraints, robot, n_u: int, dt, parts=None):
    """The built-in constraints as the kernel's arrays, from what they give through their public
    protocol (:func:`constraint_parts`, or ``parts`` when already asked), or None when they need the
    Python path.

    Returns (lo, hi, vel, acc, dt, C, d, Gf, hf, *distances): joint bounds (n,) (±inf: none), step bounds (n,)
    rad/s (inf: none), acceleration bounds (n,) rad/s² (inf: none), dt (T − 1,) seconds, hand rows C (m_h, 3 n_hands) and d (m_h,), fixed rows Gf (m_f, n_u)
    and hf (m_f,), then the twelve arrays of :func:`distance_rows` (:func:`no_distances` without
    one); several constraints of one kind are intersected or stacked.
    """
    parts = constraint_parts(constraints, robot, n_u) if parts is None else parts
    if parts is None:
        return None
    distances = None
    n, nh3 = robot.n_joints, robot.n_x
    lo, hi, vel, acc = np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf), np.full(n, np.inf)
    C, d, Gf, hf = [np.zeros((0, nh3))], [np.zeros(0)], [np.zeros((0, n_u))], [np.zeros(0)]
    for kind, value in parts:
        if kind == "posture":
            lo, hi = np.maximum(lo, value[0]), np.minimum(hi, value[1])
        elif kind == "step":
            vel = np.minimum(vel, value)
        elif kind == "acceleration":
            acc = np.minimum(acc, value)
        elif kind == "hand":
            C.append(np.atleast_2d(value[0]))
            d.append(np.atleast_1d(value[1]))
        elif kind == "fixed":
            Gf.append(np.atleast_2d(value[0]))
            hf.append(np.atleast_1d(value[1]))
        else:
            distances = value
    return tuple(kernel_array(a, float) for a in
                 (lo, hi, vel, acc, dt, np.vstack(C), np.concatenate(d), np.vstack(Gf), np.concatenate(hf))) + \
        tuple(kernel_array(a) for a in (distances or no_distances()))


def no_constraints(n: int, nh3: int, n_u: int, steps: int):
    """The kernel's constraint arrays of no constraint at all (no rows: the analytic step)."""
    return (np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf), np.full(n, np.inf), np.zeros(steps),
            np.zeros((0, nh3)), np.zeros(0), np.zeros((0, n_u)), np.zeros(0)) + no_distances()

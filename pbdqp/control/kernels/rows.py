"""The constraints of a compiled step: the built-in constraints as arrays (through their public
protocol), and the rows G u ≤ h they give at a posture, written in place (numba); the distance rows
are :func:`pbdqp.kinematics.clearance.distance_rows`."""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled
from ...kinematics.compiled import kernel_array
from ...qp.constraints import ROUNDOFF, Constraint

if compiled.available():
    from numba import njit

    from ...qp.solvers.active_set import scaled_violation


    @njit(**compiled.IN_PLACE)
    def row_count(lo, hi, vel, acc, C, Gf):
        """The number of rows :func:`fill_rows` writes for these constraint arrays."""
        m = C.shape[0] + Gf.shape[0]
        for i in range(lo.shape[0]):
            rate = vel[i] < 1e10 or acc[i] < 1e10
            m += (hi[i] < 1e10 or rate) + (lo[i] > -1e10 or rate)
        return m

    @njit(**compiled.IN_PLACE)
    def joint_bounds(i, th, lo, hi, vel, acc, v, lag, dt):
        """(up, down): joint i's row bounds S_i u ≤ up and −S_i u ≤ down of :func:`fill_rows` (the
        tighter of the posture bound and the step bound on the command's velocity; inf: none)."""
        up, down = np.inf, np.inf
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
        return up, down

    @njit(**compiled.IN_PLACE)
    def within_joint_bounds(u, th, lo, hi, vel, acc, v, lag, dt, tol):
        """Whether the step u (n,) of the joint space (S = I) violates none of :func:`fill_rows`'s
        joint rows, as the active-set QP judges a row violated (:func:`scaled_violation` > tol): then u,
        the unconstrained minimiser, is the QP's solution with no row active and the rows need not be
        written (most steps of a reproduction)."""
        for i in range(u.shape[0]):
            up, down = joint_bounds(i, th, lo, hi, vel, acc, v, lag, dt)
            if up < np.inf and scaled_violation(u[i] - up, up) > tol:
                return False
            if down < np.inf and scaled_violation(-u[i] - down, down) > tol:
                return False
        return True

    @njit(**compiled.IN_PLACE)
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
            up, down = joint_bounds(i, th, lo, hi, vel, acc, v, lag, dt)  # S_i u ≤ up, −S_i u ≤ down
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
    """The distance arrays of :func:`pbdqp.kinematics.clearance.distance_rows` without any pair."""
    return (np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros(1, dtype=np.int64),
            np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2), dtype=np.int64),
            np.zeros(0, dtype=np.int64), np.zeros((0, 15)), np.zeros((0, 2), dtype=np.int64), np.array([0.0, np.inf, 0.0, 0.0]))


#: The kernel's kinds of constraint parts and the protocol method that gives each.
PROTOCOL = (("posture", "posture_bounds"), ("step", "step_bounds"), ("acceleration", "acceleration_bounds"),
            ("hand", "hand_rows"), ("fixed", "fixed_rows"), ("distance", "distance_model"))


def protocol_of(kind: type) -> tuple:
    """The (kind, method) pairs of :data:`PROTOCOL` a constraint class answers otherwise than
    :class:`pbdqp.qp.Constraint`, whose answer to each is None (every pair for a class that is not
    a Constraint); made once per class."""
    found = _PROTOCOLS.get(kind)
    if found is None:
        base = Constraint if issubclass(kind, Constraint) else None
        found = _PROTOCOLS[kind] = tuple((part, method) for part, method in PROTOCOL
                                         if base is None or getattr(kind, method, None) is not getattr(base, method))
    return found


_PROTOCOLS: dict = {}


def constraint_parts(constraints, robot, n_u: int):
    """What each constraint gives through the public protocol (``posture_bounds``, ``step_bounds``,
    ``acceleration_bounds``, ``hand_rows``, ``fixed_rows``, ``distance_model``): a list of (kind,
    value) in the constraints' order, kind one of "posture", "step", "acceleration", "hand",
    "fixed", "distance"; None when one of them gives none (or more than one) of these, or two give
    distance models: they then need the Python path."""
    parts, distances = [], 0
    for c in constraints:
        found = []
        for kind, method in protocol_of(type(c)):  # what the base class answers is None: not asked
            value = getattr(c, method)(n_u if kind == "fixed" else robot)
            if value is not None:
                found.append((kind, value))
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
    rad/s (inf: none), acceleration bounds (n,) rad/s² (inf: none), dt (T − 1,) seconds, hand rows C (m_h, 3 n_hands) and d (m_h,),
    fixed rows Gf (m_f, n_u)
    and hf (m_f,), then the twelve arrays of :func:`pbdqp.kinematics.clearance.distance_rows` (:func:`no_distances` without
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

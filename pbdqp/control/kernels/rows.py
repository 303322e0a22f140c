"""The constraints of a compiled step: the built-in constraints as arrays (through their public
protocol), and the rows G u ≤ h they give at a posture, written in place (numba)."""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled
from ...qp.constraints import ROUNDOFF

if compiled.available():
    from numba import njit

    @njit(cache=True)
    def row_count(lo, hi, vel, acc, C, Gf):
        """The number of rows :func:`fill_rows` writes for these constraint arrays."""
        m = C.shape[0] + Gf.shape[0]
        for i in range(lo.shape[0]):
            rate = vel[i] < 1e10 or acc[i] < 1e10
            m += (hi[i] < 1e10 or rate) + (lo[i] > -1e10 or rate)
        return m

    @njit(cache=True)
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


def constraint_arrays(constraints, robot, n_u: int, dt):
    """The built-in constraints as the kernel's arrays, through their public protocol
    (``posture_bounds``, ``step_bounds``, ``hand_rows``, ``fixed_rows``), or None when one of them
    gives none (or more than one) of these: it then needs the Python path.

    Returns (lo, hi, vel, acc, dt, C, d, Gf, hf): joint bounds (n,) (±inf: none), step bounds (n,)
    rad/s (inf: none), acceleration bounds (n,) rad/s² (inf: none), dt (T − 1,) seconds, hand rows C (m_h, 3 n_hands) and d (m_h,), fixed rows Gf (m_f, n_u)
    and hf (m_f,); several constraints of one kind are intersected or stacked.
    """
    n, nh3 = robot.n_joints, robot.n_x
    lo, hi, vel, acc = np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf), np.full(n, np.inf)
    C, d, Gf, hf = [np.zeros((0, nh3))], [np.zeros(0)], [np.zeros((0, n_u))], [np.zeros(0)]
    for c in constraints:
        kinds = 0
        box = c.posture_bounds(robot)
        if box is not None:
            lo, hi, kinds = np.maximum(lo, box[0]), np.minimum(hi, box[1]), kinds + 1
        step = c.step_bounds(robot)
        if step is not None:
            vel, kinds = np.minimum(vel, step), kinds + 1
        speed_up = c.acceleration_bounds(robot)
        if speed_up is not None:
            acc, kinds = np.minimum(acc, speed_up), kinds + 1
        rows = c.hand_rows(robot)
        if rows is not None:
            C.append(np.atleast_2d(rows[0]))
            d.append(np.atleast_1d(rows[1]))
            kinds += 1
        fixed = c.fixed_rows(n_u)
        if fixed is not None:
            Gf.append(np.atleast_2d(fixed[0]))
            hf.append(np.atleast_1d(fixed[1]))
            kinds += 1
        if kinds != 1:
            return None
    return tuple(np.ascontiguousarray(a, dtype=float) for a in
                 (lo, hi, vel, acc, dt, np.vstack(C), np.concatenate(d), np.vstack(Gf), np.concatenate(hf)))


def no_constraints(n: int, nh3: int, n_u: int, steps: int):
    """The kernel's constraint arrays of no constraint at all (no rows: the analytic step)."""
    return (np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf), np.full(n, np.inf), np.zeros(steps),
            np.zeros((0, nh3)), np.zeros(0), np.zeros((0, n_u)), np.zeros(0))

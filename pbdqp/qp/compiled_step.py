"""The compiled task step (numba): frame tasks and tasks of constant form within box bounds.

One step of :func:`pbdqp.qp.task_step` with its tasks and constraints restricted to what compiles:
frame tasks (:class:`~pbdqp.qp.tasks.FrameTask`: a pose, e = log₆(T_t⁻¹ T), or a position,
e = p − p_t), the tasks of constant form (posture, joint coupling, velocity damping: their
:func:`~pbdqp.qp.lagrange.constant_terms`), and joint and velocity limits (per joint: a box on
the step u = Δθ). The step is the same QP: its normal equations P u = b,

    P = Σ_frames JₑᵀWJₑ + μ I + P₀,  b = Σ_frames JₑᵀW(−gain · e) + k₀ − K₀ θ,

with μ each frame's Levenberg–Marquardt term, solved with the box's rows by the compiled dual
active set (:func:`pbdqp.qp.solvers.active_set.solve`). Tested equal to the Python step.
"""

from __future__ import annotations

import numpy as np

from ..kinematics import compiled

if compiled.available():
    from numba import njit

    from ..kinematics.compiled import IN_PLACE
    from ..kinematics.frames import frame_kinematics, jlog6, log6
    from .solvers.active_set import solve as active_set_solve

    @njit(**IN_PLACE)
    def task_step_kernel(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                         hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj, Rf, Jl,
                         R_t, p_t, W, gain, lm, position_only, P0, k0, K0, lo, hi, vmax, dt,
                         P, b, negb, Je, RE, pE, e, JL, C, G, h, u, lam, active, L, Y, S, Ls, d, r, w, tmp, idx, tol, max_iter):
        """The step u (n,) from θ (module docstring): the frame tree's arrays, the frames' work arrays
        (:func:`pbdqp.kinematics.frames.frame_work`), each frame task's target (R_t (k, 3, 3), p_t
        (k, 3)), weight W (k, 6, 6) (the position block for a position task), gain, lm and kind; the
        constant terms P0, k0, K0; the joint bounds lo, hi (n,) radians and speeds vmax (n,) rad/s
        (±inf: none) over dt seconds; the rest work arrays. Returns (status, iterations, rows)."""
        n = theta.shape[0]
        frame_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                         hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj, Rf, Jl)
        for a in range(n):
            s = k0[a]
            for c in range(n):
                P[a, c] = P0[a, c]
                s -= K0[a, c] * theta[c]
            b[a] = s
        for f in range(R_t.shape[0]):
            if position_only[f]:
                m = 3
                for a in range(3):
                    e[a] = x[3 * f + a] - p_t[f, a]
                    for c in range(n):
                        Je[a, c] = J[3 * f + a, c]
            else:
                m = 6
                for a in range(3):  # E = T_t⁻¹ T: R_tᵀ R, R_tᵀ (p − p_t)
                    s = 0.0
                    for c in range(3):
                        s += R_t[f, c, a] * (x[3 * f + c] - p_t[f, c])
                        t = 0.0
                        for q in range(3):
                            t += R_t[f, q, a] * Rf[f, q, c]
                        RE[a, c] = t
                    pE[a] = s
                log6(RE, pE, e)
                jlog6(RE, pE, JL, C)
                for a in range(6):
                    for c in range(n):
                        s = 0.0
                        for q in range(6):
                            s += JL[a, q] * Jl[f, q, c]
                        Je[a, c] = s
            g = gain[f]
            mu = 0.0
            for a in range(m):  # c = −g e; μ = lm cᵀWc; P += JₑᵀWJₑ, b += JₑᵀWc
                s = 0.0
                for q in range(m):
                    s += W[f, a, q] * e[q]
                mu += e[a] * s
                for c in range(n):
                    b[c] -= g * Je[a, c] * s
            mu *= lm[f] * g * g
            for c in range(n):
                for c2 in range(c, n):
                    s = 0.0
                    for a in range(m):
                        t = 0.0
                        for q in range(m):
                            t += W[f, a, q] * Je[q, c2]
                        s += Je[a, c] * t
                    P[c, c2] += s
                    if c2 != c:
                        P[c2, c] += s
                P[c, c] += mu
        rows = 0
        for a in range(n):  # the box: max(lo − θ, −v dt) ≤ u ≤ min(hi − θ, v dt)
            upper = min(hi[a] - theta[a], vmax[a] * dt)
            lower = max(lo[a] - theta[a], -vmax[a] * dt)
            if upper < np.inf:
                for c in range(n):
                    G[rows, c] = 0.0
                G[rows, a] = 1.0
                h[rows] = upper
                rows += 1
            if lower > -np.inf:
                for c in range(n):
                    G[rows, c] = 0.0
                G[rows, a] = -1.0
                h[rows] = -lower
                rows += 1
        for a in range(n):
            negb[a] = -b[a]
        status, iterations = active_set_solve(P, negb, G[:rows], h[:rows], u, lam[:rows], active[:rows], L, Y, S, Ls, d, r, w, tmp,
                                              idx, tol, max_iter, False)
        return status, iterations, rows


def step_work(n: int) -> tuple:
    """The work arrays of :func:`task_step_kernel` after the targets and bounds: P, b, negb, Je, RE,
    pE, e, JL, C, G, h, u, lam, active, then the active set's (L, Y, S, Ls, d, r, w, tmp, idx)."""
    return (np.empty((n, n)), np.empty(n), np.empty(n), np.empty((6, n)), np.empty((3, 3)), np.empty(3), np.empty(6),
            np.empty((6, 6)), np.empty((3, 3)), np.empty((2 * n, n)), np.empty(2 * n), np.empty(n), np.empty(2 * n),
            np.empty(2 * n, dtype=np.bool_), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty(n),
            np.empty(n), np.empty(n), np.empty(n), np.empty(n, dtype=np.int64))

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

#: the kernel's status for a posture that is not finite (after the active set's codes)
NOT_FINITE = 4

if compiled.available():
    from numba import njit

    from ..kinematics.compiled import IN_PLACE
    from ..kinematics.frames import frame_kinematics, jlog6, log6
    from .solvers.active_set import solve as active_set_solve

    @njit(**IN_PLACE)
    def task_step_kernel(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                         hand_rotation, held, reference, length, shortcut, spec, terms, dt, buffer, idx, active, tol, max_iter):
        """The step u (n,) from θ (module docstring), written into ``buffer[:n]``. The frame tree's
        arrays; ``spec`` (k, 51), each frame task's target rotation (9) and position (3), weight W
        (36: the position block for a position task), gain, lm and kind (1: a position);
        ``terms`` (n, 2n + 4): P0, K0, k0, then the joint bounds lo, hi (radians) and speeds (rad/s;
        ±inf: none) over ``dt`` seconds; ``buffer`` (:func:`buffer_size`), ``idx`` (n,) int and
        ``active`` (2n,) bool work arrays. Returns (status, iterations); NOT_FINITE when θ is not
        finite. (Few arrays: a compiled call costs ~60 ns per array argument.)"""
        n, k, nt = theta.shape[0], spec.shape[0], parent.shape[0]
        for a in range(n):
            if not np.isfinite(theta[a]):
                return NOT_FINITE, 0
        o = 0
        u = buffer[o:o + n]
        o += n
        R = buffer[o:o + 9 * nt].reshape((nt, 3, 3))
        o += 9 * nt
        p = buffer[o:o + 3 * nt].reshape((nt, 3))
        o += 3 * nt
        x = buffer[o:o + 3 * k]
        o += 3 * k
        J = buffer[o:o + 3 * k * n].reshape((3 * k, n))
        o += 3 * k * n
        M = buffer[o:o + 9].reshape((3, 3))
        o += 9
        Rj = buffer[o:o + 9].reshape((3, 3))
        o += 9
        Rf = buffer[o:o + 9 * k].reshape((k, 3, 3))
        o += 9 * k
        Jl = buffer[o:o + 6 * k * n].reshape((k, 6, n))
        o += 6 * k * n
        P = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        b = buffer[o:o + n]
        o += n
        negb = buffer[o:o + n]
        o += n
        Je = buffer[o:o + 6 * n].reshape((6, n))
        o += 6 * n
        RE = buffer[o:o + 9].reshape((3, 3))
        o += 9
        pE = buffer[o:o + 3]
        o += 3
        e = buffer[o:o + 6]
        o += 6
        JL = buffer[o:o + 36].reshape((6, 6))
        o += 36
        C = buffer[o:o + 9].reshape((3, 3))
        o += 9
        G = buffer[o:o + 2 * n * n].reshape((2 * n, n))
        o += 2 * n * n
        h = buffer[o:o + 2 * n]
        o += 2 * n
        lam = buffer[o:o + 2 * n]
        o += 2 * n
        L = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        Y = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        S = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        Ls = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        d = buffer[o:o + n]
        o += n
        r = buffer[o:o + n]
        o += n
        w = buffer[o:o + n]
        o += n
        tmp = buffer[o:o + n]
        o += n
        frame_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                         hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj, Rf, Jl)
        for a in range(n):  # P0, b = k0 − K0 θ
            s = terms[a, 2 * n]
            for c in range(n):
                P[a, c] = terms[a, c]
                s -= terms[a, n + c] * theta[c]
            b[a] = s
        for f in range(k):
            if spec[f, 50] > 0.5:  # a position: e = p − p_t, its world rows
                m = 3
                for a in range(3):
                    e[a] = x[3 * f + a] - spec[f, 9 + a]
                    for c in range(n):
                        Je[a, c] = J[3 * f + a, c]
            else:  # a pose: E = T_t⁻¹ T = (R_tᵀ R, R_tᵀ (p − p_t)), e = log₆ E, Jₑ = Jlog₆(E) J_local
                m = 6
                for a in range(3):
                    s = 0.0
                    for c in range(3):
                        s += spec[f, 3 * c + a] * (x[3 * f + c] - spec[f, 9 + c])
                        t = 0.0
                        for q in range(3):
                            t += spec[f, 3 * q + a] * Rf[f, q, c]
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
            g = spec[f, 48]
            mu = 0.0
            for a in range(m):  # c = −g e; μ = lm cᵀWc; P += JₑᵀWJₑ, b += JₑᵀWc
                s = 0.0
                for q in range(m):
                    s += spec[f, 12 + 6 * a + q] * e[q]
                mu += e[a] * s
                for c in range(n):
                    b[c] -= g * Je[a, c] * s
            mu *= spec[f, 49] * g * g
            for c in range(n):
                for c2 in range(c, n):
                    s = 0.0
                    for a in range(m):
                        t = 0.0
                        for q in range(m):
                            t += spec[f, 12 + 6 * a + q] * Je[q, c2]
                        s += Je[a, c] * t
                    P[c, c2] += s
                    if c2 != c:
                        P[c2, c] += s
                P[c, c] += mu
        rows = 0
        for a in range(n):  # the box: max(lo − θ, −v dt) ≤ u ≤ min(hi − θ, v dt)
            speed = terms[a, 2 * n + 3] * dt
            upper = min(terms[a, 2 * n + 2] - theta[a], speed)
            lower = max(terms[a, 2 * n + 1] - theta[a], -speed)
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
        return active_set_solve(P, negb, G[:rows], h[:rows], u, lam[:rows], active[:rows], L, Y, S, Ls, d, r, w, tmp, idx, tol,
                                max_iter, False)


def buffer_size(n: int, n_tree: int, k: int) -> int:
    """Floats in :func:`task_step_kernel`'s work buffer for n joints, a tree of n_tree joints and k frames."""
    return n + 12 * n_tree + 3 * k + 3 * k * n + 18 + 9 * k + 6 * k * n + n * n + 2 * n + 6 * n + 63 + 2 * n * n + 4 * n \
        + 4 * n * n + 4 * n

"""The compiled rollout (numba): the controller for contexts × steps, one context after the other
on the calling thread (:func:`rollout_serial`); :mod:`.launch` calls it from Python, for one
context or spread over the cores.

This module holds compiled code only: numba's cache of a function is keyed by its file, so an edit
of the Python around the kernels (in :mod:`.launch`) does not make an installation compile them again.
"""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled
from ...qp.solvers.active_set import NOT_PD, TOL

#: iteration limit of the compiled QP of one step
MAX_ITER = 1000

if compiled.available():
    from numba import njit

    from ...kinematics.compiled import hand_kinematics
    from ...qp.solvers.active_set import solve as active_set_solve
    from .algebra import cholesky_solve, matmul, project, quad_diff, step_normal_equations
    from .rows import distance_count, distance_rows, fill_rows, row_count

    @njit(cache=True, error_model="numpy", nogil=True)
    def rollout_serial(j0, j1, end_state, theta0, prior, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                       W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, Wx_step, aim_th, aim_x, aim_y, cons, theta, X, H, failed,
                       codes, n_active, iters):
        """Every context b of O, one after the other on the calling thread, from theta0 at step j0 to
        step j1: θ, x, H and the step's records written at index j − j0 of the outputs (x and H at j1
        only when ``end_state``); the object O[b] moves by Odot[b] per step; prior (2, n) holds the
        last command's joint velocity before step j0 (rad/s; 0: at rest) and the lag θ0 − the last
        command (radians; 0 in a rollout, after the first step). The step: kinematics, H of eq. 12,
        the normal equations, the analytic solve or the QP, the integration θ + S u. A context
        whose step fails gets its step in ``failed``, its code in ``codes`` and NaN after it; the
        next context goes on. (One function, not a call per context: numba would optimise a
        called step again inside its caller, some 9 s more at an installation's first run.) H is
        eq. 12's against ξ̂ (xi_hat_*) and W; the step tracks aim_* (the controller's ξ̂)."""
        parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors, hand_rotation, held, reference, length = tree
        lo, hi, vel, acc, dts, C, dh, Gf, hf, ball_joint, ball_centre, ball_radius, body_start, body_joint, body_centre, body_radius, \
            obstacle_pairs, kinds, params, self_pairs, limits = cons
        n, nj = theta0.shape[0], parent.shape[0]
        nh3, ny = 3 * hand_joint.shape[0] + 3 * held.shape[0], O.shape[1]  # n_x: positions, then orientations
        Dt, Dx, Dy, nu = A_th.shape[1], A_x.shape[1], A_y.shape[1], S.shape[1]
        m = row_count(lo, hi, vel, acc, C, Gf) + distance_count(body_start, obstacle_pairs, self_pairs)  # at most
        centres, bounds, grad, nrm = np.empty((ball_joint.shape[0], 3)), np.empty((body_joint.shape[0], 3)), np.empty(n), np.empty(3)
        R, p = np.empty((nj, 3, 3)), np.empty((nj, 3))
        x, J, y = np.empty(nh3), np.empty((nh3, n)), np.empty(ny)
        xt, xx, xy = np.empty(Dt), np.empty(Dx), np.empty(Dy)
        Mx, WMx, JS = np.empty((Dx, nu)), np.empty((Dx, nu)), np.empty((nh3, nu))
        P, L, q, g = np.empty((nu, nu)), np.empty((nu, nu)), np.empty(nu), np.empty(Dx)
        z, u = np.empty(nu), np.empty(nu)
        c1, c2, c4 = np.empty(Dt), np.empty(Dx), np.empty(Dy)
        M, Rj = np.empty((3, 3)), np.empty((3, 3))
        G, h, lam, act = np.empty((m, nu)), np.empty(m), np.empty(m), np.empty(m, dtype=np.bool_)
        Y, Sm, Ls = np.empty((nu, nu)), np.empty((nu, nu)), np.empty((nu, nu))
        d, r, w, tmp, idx = np.empty(nu), np.empty(nu), np.empty(nu), np.empty(nu), np.empty(nu, dtype=np.int64)
        negq = np.empty(nu)
        for b in range(O.shape[0]):
            identity = nu == n  # the joint space: S = I, so J̃ S = J̃
            if identity:
                for i in range(n):
                    for a in range(nu):
                        if S[i, a] != (1.0 if i == a else 0.0):
                            identity = False
            th, vp, lag = theta0.copy(), prior[0].copy(), prior[1].copy()
            for j in range(j0, j1 + 1):
                jo = j - j0  # the outputs' index
                for i in range(n):
                    theta[b, jo, i] = th[i]
                if j == j1 and not end_state:
                    break
                hand_kinematics(th, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                                ancestors, hand_rotation, held, reference, length, R, p, x, J, M, Rj)
                for i in range(nh3):
                    X[b, jo, i] = x[i]
                for i in range(ny):  # y = E x − O: the hands seen from each frame's origin (one frame: x − o)
                    y[i] = x[i % nh3] - O[b, i]
                project(th, m_th, A_th, xt)
                project(x, m_x, A_x, xx)
                project(y, m_y, A_y, xy)
                H[b, jo] = quad_diff(xt, xi_hat_th[j], W_th[j]) + quad_diff(xx, xi_hat_x[j], W_x[j]) + quad_diff(xy, xi_hat_y[j], W_y[j])
                if j == j1:
                    break
                k = j + 1
                for i in range(Dt):
                    c1[i] = aim_th[k, i] - xt[i]
                for i in range(Dx):
                    c2[i] = aim_x[k, i] - xx[i]
                for i in range(Dy):  # c4 = ξ̂^y − ξ^y + A^yᵀȯ, ȯ the object's motion over the step
                    s = aim_y[k, i] - xy[i]
                    for c in range(ny):
                        s += A_y[c, i] * Odot[b, c]
                    c4[i] = s
                if identity:
                    for i in range(nh3):
                        for a in range(nu):
                            JS[i, a] = J[i, a]
                else:
                    matmul(J, S, JS, False)  # J̃ S
                matmul(A_x, JS, Mx, True)  # Mx = A^xᵀ J̃ S (eq. 6)
                step_normal_equations(P_const[k], WM_theta[k], Wx_step[k], W_hand[k], AzW_y[k], Mx, c1, c2, c4, g, WMx, P, q)
                if m == 0:
                    code = 0 if cholesky_solve(P, q, L, z, u) else NOT_PD
                    iters[b, jo] = 1
                else:  # the QP min ½uᵀPu − qᵀu s.t. G u ≤ h (its unconstrained minimiser is the step above)
                    mm = fill_rows(th, x, S, JS, lo, hi, vel, acc, vp, lag, dts[j], C, dh, Gf, hf, G, h)
                    mm = distance_rows(R, p, parent, axis, revolute, column, S, ball_joint, ball_centre, ball_radius, body_start, body_joint,
                                       body_centre, body_radius, obstacle_pairs, kinds, params, self_pairs, limits, lag, centres, bounds,
                                       grad, nrm, G, h, mm)
                    for a in range(nu):
                        negq[a] = -q[a]
                    code, its = active_set_solve(P, negq, G[:mm], h[:mm], u, lam[:mm], act[:mm], L, Y, Sm, Ls, d, r, w, tmp, idx, TOL, MAX_ITER)
                    iters[b, jo] = its
                    na = 0
                    for i in range(mm):
                        na += act[i]
                    n_active[b, jo] = na
                if code != 0:
                    failed[b] = k
                    codes[b] = code
                    for jj in range(jo + 1, theta.shape[1]):
                        theta[b, jj] = np.nan
                        X[b, jj] = np.nan
                        H[b, jj] = np.nan
                    break  # the context failed: the next one
                for i in range(n):
                    s = 0.0
                    for a in range(nu):
                        s += S[i, a] * u[a]
                    th[i] += s
                    vp[i] = (s + lag[i]) / dts[j] if dts[j] > 0 else 0.0  # the command's velocity
                    lag[i] = 0.0

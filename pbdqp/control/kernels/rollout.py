"""The compiled rollout (numba): the controller for contexts × steps, one context after the other
on the calling thread (:func:`rollout_serial`); :mod:`.launch` calls it from Python, for one
context or spread over the cores.

This module holds compiled code only: numba's cache of a function is keyed by its file, so an edit
of the Python around the kernels (in :mod:`.launch`) does not make an installation compile them again.
"""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled
from ...kinematics.clearance import CORRECTIONS
from ...qp.solvers.active_set import NOT_PD, TOL

#: iteration limit of the compiled QP of one step
MAX_ITER = 1000

if compiled.available():
    from numba import njit

    from ...kinematics.compiled import hand_kinematics
    from ...qp.compiled_step import frame_terms, frame_work_size
    from ...qp.solvers.active_set import solve as active_set_solve
    from .algebra import cholesky_solve, matmul, project, step_normal_equations
    from .metric import step_metric
    from .phase import advanced, blend_blocks, blend_rows, lag_ratio, rate, split, stack_factors, waited_rate
    from ...kinematics.clearance import arc_corrections, distance_count, distance_rows, skipped_pairs
    from ...kinematics.sliding import add_pushes
    from .rows import fill_rows, row_count, within_joint_bounds

    @njit(cache=True, error_model="numpy", nogil=True)
    def solve_again(P, q, negq, G, h, u, u_held, lam, act, L, Y, Sm, Ls, d, r, w, tmp, idx):
        """The step's QP min ½uᵀPu − qᵀu s.t. G u ≤ h solved again (its cost or rows changed: the
        sliding step's pushes, the arcs' corrections) from scratch, u (n_u,) ← its answer, or left as
        it was (kept in u_held) when it finds none. Returns the iterations."""
        for a in range(u.shape[0]):
            negq[a] = -q[a]
            u_held[a] = u[a]
        code, its = active_set_solve(P, negq, G, h, u, lam, act, L, Y, Sm, Ls, d, r, w, tmp, idx, TOL, MAX_ITER, False)
        if code != 0:
            for a in range(u.shape[0]):
                u[a] = u_held[a]
        return its

    @njit(cache=True, error_model="numpy", nogil=True)
    def rollout_serial(s0, advance, n_steps, end_state, metric, theta0, prior, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th,
                       xi_hat_x, xi_hat_y, W_th, W_x, W_y, P_const, WM_theta, RA_hand, AzW_y, Wx_step, aim_th, aim_x, aim_y, homing, frames,
                       cons, pace, wait, theta, X, Y, H, phases, lengths, failed, codes, n_active, iters):
        """Every context b of O, one after the other on the calling thread, from theta0 at the
        phase s0 (a skill step, fractional between whole steps) for at most ``n_steps`` steps, or
        until the phase reaches the skill's last step T − 1: θ, x, y (the hands seen from each frame's
        origin, E x − o in the world's axes: the y of eq. 1 for the paper's skill), H, the phase and the
        step's records written at the step's index of the outputs (x, y and H of the last posture only when
        ``end_state``; H not at all without ``metric``: the caller computes it when it is read,
        :func:`pbdqp.control.kernels.metric.posture_metric`), the number of postures written in
        ``lengths``; the object O[b] moves by Odot[b] per step; prior (2, n) holds the last command's joint velocity before the first step
        (rad/s; 0: at rest) and the lag θ0 − the last command (radians; 0 in a rollout, after the
        first step).

        The step: kinematics, H of eq. 12 against the targets at the phase s (:func:`step_metric`),
        the phase's advance (:mod:`pbdqp.control.phase`: s' = min(s + rate · advance, T − 1), the
        rate from how far the hands lag their aims at s, ``pace`` = (gain, aims (T, R, 3), tolerances (T, R), columns
        (3R,)); gain < 0: the clock, rate 1; the rate 1 again once the wait stops making progress,
        :func:`pbdqp.control.kernels.phase.waited_rate`, its state wait[b] (4,) kept across calls), the normal
        equations towards the targets at s' (with the extra frame tasks' terms, ``frames`` = (frame
        tree, spec) of :func:`pbdqp.qp.compiled_step.frame_terms`, no rows in spec: none; and
        ``homing`` w Nᵀ (n_u, n), b + w Nᵀ(θ̄ − θ): the undemonstrated directions held at the mean
        posture m_th, :func:`pbdqp.qp.lagrange.normal_equations`; (0, n): none; (n_u, n + 1): its last
        column a constant k' added to b, the constant tasks' :func:`pbdqp.qp.lagrange.constant_terms`
        folded in by :func:`pbdqp.control.kernels.launch.with_extra_tasks`), the
        analytic solve or the QP, the integration θ + S u. Targets between whole steps are
        interpolated linearly (ξ̂ and W, and the step weights, linear in W). A context whose step
        fails gets its step in ``failed``, its code in ``codes`` and NaN after it; the next context
        goes on. (One function, not a call per context: numba would optimise a called step again
        inside its caller, some 9 s more at an installation's first run.) H is eq. 12's against ξ̂
        (xi_hat_*) and W; the step tracks aim_* (the controller's ξ̂)."""
        (parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors, hand_rotation, held, reference, length,
         shortcut) = tree
        lo, hi, vel, acc, dts, C, dh, Gf, hf, ball_joint, ball_centre, ball_radius, body_start, body_joint, body_centre, body_radius, \
            obstacle_pairs, kinds, params, self_pairs, limits = cons
        gain, aims, tolerances, columns = pace
        n, nj = theta0.shape[0], parent.shape[0]
        nh3, ny = 3 * hand_joint.shape[0] + 3 * held.shape[0], O.shape[1]  # n_x: positions, then orientations
        Dt, Dx, Dy, nu = A_th.shape[1], A_x.shape[1], A_y.shape[1], S.shape[1]
        last = W_th.shape[0] - 1  # the skill's last step
        m = row_count(lo, hi, vel, acc, C, Gf) + distance_count(body_start, obstacle_pairs, self_pairs)  # at most
        centres, bounds, grad, nrm = np.empty((ball_joint.shape[0], 3)), np.empty((body_joint.shape[0], 3)), np.empty(n), np.empty(3)
        R, p = np.empty((nj, 3, 3)), np.empty((nj, 3))
        x, J, y = np.empty(nh3), np.empty((nh3, n)), np.empty(ny)
        xt, xx, xy = np.empty(Dt), np.empty(Dx), np.empty(Dy)
        K, Ag, JS = np.empty((2 * Dx, nu)), np.empty(nh3), np.empty((nh3, nu))  # K = R A^xᵀ J̃S: one factor's rows, or two stacked
        P, L, q, g = np.empty((nu, nu)), np.empty((nu, nu)), np.empty(nu), np.empty(Dx)
        z, u = np.empty(nu), np.empty(nu)
        c1, c2, c4 = np.empty(Dt), np.empty(Dx), np.empty(Dy)
        M, Rj = np.empty((3, 3)), np.empty((3, 3))
        G, h, lam, act = np.empty((m, nu)), np.empty(m), np.empty(m), np.empty(m, dtype=np.bool_)
        which, dist = np.empty((m, 2), dtype=np.int64), np.empty(m)  # the distance rows' pairs and distances
        Yq, Sm, Ls = np.empty((nu, nu)), np.empty((nu, nu)), np.empty((nu, nu))  # the QP's work arrays
        d, r, w, tmp, idx = np.empty(nu), np.empty(nu), np.empty(nu), np.empty(nu), np.empty(nu, dtype=np.int64)
        negq = np.empty(nu)
        sliding = limits[2] > 0.0 and obstacle_pairs.shape[0] > 0  # Collisions(slide=True): the sliding step
        u_star, u_held, slide_work, theta_new = np.empty(nu), np.empty(nu), np.empty(15 + nu), np.empty(n)
        # the targets between two whole steps (interpolated; a whole step reads its rows directly)
        bx_th, bx_x, bx_y = np.empty(Dt), np.empty(Dx), np.empty(Dy)
        bW_th, bW_x, bW_y = np.empty((Dt, Dt)), np.empty((Dx, Dx)), np.empty((Dy, Dy))
        b_aim_th, b_aim_x, b_aim_y = np.empty(Dt), np.empty(Dx), np.empty(Dy)
        bP, bWM = np.empty_like(P_const[0]), np.empty_like(WM_theta[0])
        bRA, bAzW, bWx = np.empty((2 * RA_hand.shape[1], RA_hand.shape[2])), np.empty_like(AzW_y[0]), np.empty_like(Wx_step[0])
        frame_tree, frame_spec = frames
        frame_work = np.empty(frame_work_size(n, nu, frame_tree[0].shape[0], frame_tree[7].shape[0]))
        for b in range(O.shape[0]):
            identity = nu == n  # the joint space: S = I, so J̃ S = J̃
            if identity:
                for i in range(n):
                    for a2 in range(nu):
                        if S[i, a2] != (1.0 if i == a2 else 0.0):
                            identity = False
            # only joint rows (±u_i ≤ bound): a step whose unconstrained minimiser keeps them needs no QP
            joint_rows_only = identity and C.shape[0] == 0 and Gf.shape[0] == 0 and ball_joint.shape[0] == 0
            JSb = J if identity else JS  # J̃ S: J̃ itself in the joint space
            moving = False  # whether the object moves (ȯ ≠ 0; 0 in the paper): else A^yᵀȯ is not summed
            for c in range(ny):
                if Odot[b, c] != 0.0:
                    moving = True
            th, vp, lag = theta0.copy(), prior[0].copy(), prior[1].copy()
            ph = s0
            for jo in range(n_steps + 1):  # jo: the outputs' index
                for i in range(n):
                    theta[b, jo, i] = th[i]
                phases[b, jo] = ph
                lengths[b] = jo + 1
                if jo == n_steps and not end_state:
                    break
                hand_kinematics(th, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                                ancestors, hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj)
                for i in range(nh3):
                    X[b, jo, i] = x[i]
                for f in range(ny // nh3):  # y = E x − O: the hands seen from each frame's origin (one frame: x − o)
                    for i in range(nh3):
                        y[f * nh3 + i] = x[i] - O[b, f * nh3 + i]
                for i in range(ny):
                    Y[b, jo, i] = y[i]
                project(th, m_th, A_th, xt)
                project(x, m_x, A_x, xx)
                project(y, m_y, A_y, xy)
                j, a = split(ph, last)  # the phase: step j, a of the way to j + 1
                if metric:
                    H[b, jo] = step_metric(xt, xx, xy, j, a, xi_hat_th, xi_hat_x, xi_hat_y, W_th, W_x, W_y, bx_th, bx_x, bx_y, bW_th, bW_x,
                                           bW_y)
                if jo == n_steps or ph >= last:
                    break
                if gain < 0.0:
                    pace_rate = 1.0
                else:
                    ratio = lag_ratio(x, y, aims, tolerances, columns, j, a)
                    pace_rate = waited_rate(ratio, rate(ratio, gain), wait[b], lag, advance, last)
                nxt = advanced(ph, pace_rate, advance, last)
                k, ak = split(nxt, last)
                if ak == 0.0:
                    at_th, at_x, at_y = aim_th[k], aim_x[k], aim_y[k]
                else:
                    blend_rows(aim_th, k, ak, b_aim_th)
                    blend_rows(aim_x, k, ak, b_aim_x)
                    blend_rows(aim_y, k, ak, b_aim_y)
                    at_th, at_x, at_y = b_aim_th, b_aim_x, b_aim_y
                for i in range(Dt):
                    c1[i] = at_th[i] - xt[i]
                for i in range(Dx):
                    c2[i] = at_x[i] - xx[i]
                for i in range(Dy):  # c4 = ξ̂^y − ξ^y + A^yᵀȯ, ȯ the object's motion over the step
                    s = at_y[i] - xy[i]
                    if moving:
                        for c in range(ny):
                            s += A_y[c, i] * Odot[b, c]
                    c4[i] = s
                if not identity:
                    matmul(J, S, JS, False)  # J̃ S
                if ak == 0.0:  # Mₓ = A^xᵀ J̃ S (eq. 6) enters through the factor R A^xᵀ of W_hand
                    step_normal_equations(P_const[k], WM_theta[k], Wx_step[k], AzW_y[k], A_x, RA_hand[k], JSb, c1, c2, c4, g, Ag, K, P,
                                          q)
                else:
                    blend_blocks(P_const, k, ak, bP)
                    blend_blocks(WM_theta, k, ak, bWM)
                    blend_blocks(Wx_step, k, ak, bWx)
                    stack_factors(RA_hand, k, ak, bRA)  # W_hand blended as its two factors stacked
                    blend_blocks(AzW_y, k, ak, bAzW)
                    step_normal_equations(bP, bWM, bWx, bAzW, A_x, bRA, JSb, c1, c2, c4, g, Ag, K, P, q)
                for a2 in range(homing.shape[0]):  # b + w Nᵀ(θ̄ − θ) (joint space), + a constant column's k'
                    s = homing[a2, n] if homing.shape[1] > n else 0.0
                    for i in range(n):
                        s += homing[a2, i] * (m_th[i] - th[i])
                    q[a2] += s
                if frame_spec.shape[0] > 0:  # extra frame tasks (pbdqp.qp.FrameTask): their terms at θ
                    frame_terms(th, frame_tree, frame_spec, S, identity, P, q, frame_work)
                dt = dts[min(j, dts.shape[0] - 1)]  # the step's period, seconds
                if m == 0:
                    code = 0 if cholesky_solve(P, q, L, z, u) else NOT_PD
                    iters[b, jo] = 1
                else:
                    # joint rows only: the unconstrained minimiser (L and u kept for the QP) first
                    factored = joint_rows_only and cholesky_solve(P, q, L, z, u)
                    if factored and within_joint_bounds(u, th, lo, hi, vel, acc, vp, lag, dt, TOL):
                        code, its, na = 0, 0, 0  # it keeps every joint row: the QP's own answer, no row written
                    else:  # the QP min ½uᵀPu − qᵀu s.t. G u ≤ h (its unconstrained minimiser is the step above)
                        mm = fill_rows(th, x, S, JSb, lo, hi, vel, acc, vp, lag, dt, C, dh, Gf, hf, G, h)
                        m0 = mm  # the distance rows from here on
                        skip_from, skip_to = skipped_pairs(limits, np.rint(nxt))  # a held object's pairs off the hand at the aimed step
                        mm = distance_rows(R, p, parent, axis, revolute, column, S, ball_joint, ball_centre, ball_radius, body_start,
                                           body_joint, body_centre, body_radius, obstacle_pairs, kinds, params, self_pairs, limits, lag,
                                           True, centres, bounds, grad, nrm, G, h, which, dist, mm, skip_from, skip_to)
                        for a2 in range(nu):
                            negq[a2] = -q[a2]
                        code, its = active_set_solve(P, negq, G[:mm], h[:mm], u, lam[:mm], act[:mm], L, Yq, Sm, Ls, d, r, w, tmp, idx, TOL,
                                                     MAX_ITER, factored)
                        if sliding and code == 0 and cholesky_solve(P, q, Ls, z, u_star) and \
                                add_pushes(R, p, parent, axis, revolute, column, S, ball_joint, ball_radius, kinds, params, limits,
                                           centres, which, dist, G, m0, mm, u_star, u, P, q, grad, nrm, slide_work) > 0:
                            its += solve_again(P, q, negq, G[:mm], h[:mm], u, u_held, lam[:mm], act[:mm], L, Yq, Sm, Ls, d, r, w, tmp,
                                               idx)  # the pushes added to the cost, the same rows
                        # the distance rows tightened by what the step's arcs missed, and the QP again (R, p, x, J, centres reused)
                        for _ in range(CORRECTIONS if code == 0 else 0):
                            if arc_corrections(th, u, S, tree, ball_joint, ball_centre, ball_radius, kinds, params, limits, which, dist,
                                               G, h, m0, mm, R, p, x, J, M, Rj, centres, nrm, theta_new) == 0:
                                break
                            its += solve_again(P, q, negq, G[:mm], h[:mm], u, u_held, lam[:mm], act[:mm], L, Yq, Sm, Ls, d, r, w, tmp,
                                               idx)
                        na = 0
                        for i in range(mm):
                            na += act[i]
                    iters[b, jo] = its
                    n_active[b, jo] = na
                if code != 0:
                    failed[b] = int(round(nxt))
                    codes[b] = code
                    for jj in range(jo + 1, theta.shape[1]):
                        theta[b, jj] = np.nan
                        X[b, jj] = np.nan
                        Y[b, jj] = np.nan
                        H[b, jj] = np.nan
                        phases[b, jj] = np.nan
                    lengths[b] = theta.shape[1]
                    break  # the context failed: the next one
                for i in range(n):
                    if identity:  # S u with S = I: u, the same number as the sum of its one term
                        s = u[i]
                    else:
                        s = 0.0
                        for a2 in range(nu):
                            s += S[i, a2] * u[a2]
                    th[i] += s
                    vp[i] = (s + lag[i]) / dt if dt > 0 else 0.0  # the command's velocity
                    lag[i] = 0.0
                ph = nxt

"""The compiled rollout (numba): B contexts × T steps of the controller in one call, serially (one
context: no parallel launch, no waiting for a second core under load) or spread over the cores.

A batch is spread over the cores by threads, each running the one serial kernel on its share of
the contexts with the GIL released (``nogil``). A ``parallel=True`` (prange) twin of the same loop
would be a second compiled kernel: numba inlines the whole step into its parallel body and
optimises it again, which took about five minutes on a 2-core machine at an installation's first
batch (measured in the test suite's workers); the threads need nothing compiled beyond the serial
kernel that every single reproduction already uses."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import threading

import numpy as np

from ...errors import InfeasibleStepError, NotPositiveDefiniteError
from ...kinematics import compiled
from ...kinematics.compiled import kernel_array
from ...qp.solvers.active_set import NOT_PD, STATUS, TOL
from .rows import no_constraints

#: iteration limit of the compiled QP of one step
MAX_ITER = 1000

if compiled.available():
    from numba import njit

    from ...kinematics.compiled import hand_kinematics
    from ...qp.solvers.active_set import solve as active_set_solve
    from .algebra import cholesky_solve, matmul, project, quad_diff, step_normal_equations
    from .rows import distance_count, distance_rows, fill_rows, row_count

    @njit(cache=True)
    def rollout_context(b, j0, j1, end_state, theta0, prior, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                         W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, Wx_step, cons, theta, X, H, failed, codes, n_active, iters):
        """Context b from theta0 at step j0 to step j1: θ, x, H and the step's records written at
        index j − j0 of the outputs (x and H at j1 only when ``end_state``); the object O[b] moves by
        Odot[b] per step; prior (2, n) holds the last command's joint velocity before step j0 (rad/s; 0:
        at rest) and the lag θ0 − the last command (radians; 0 in a rollout, after the first step). The step:
        kinematics, H of eq. 12, the normal equations, the analytic solve or the QP, the integration
        θ + S u."""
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
        identity = nu == n  # the joint space: S = I, so J̃ S = J̃
        if identity:
            for i in range(n):
                for a in range(nu):
                    if S[i, a] != (1.0 if i == a else 0.0):
                        identity = False
        th, vp, lag = theta0.copy(), prior[0].copy(), prior[1].copy()
        for j in range(j0, j1 + 1):
            jo = j - j0  # the outputs' index
            theta[b, jo] = th
            if j == j1 and not end_state:
                break
            hand_kinematics(th, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                            ancestors, hand_rotation, held, reference, length, R, p, x, J, M, Rj)
            X[b, jo] = x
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
                c1[i] = xi_hat_th[k, i] - xt[i]
            for i in range(Dx):
                c2[i] = xi_hat_x[k, i] - xx[i]
            for i in range(Dy):  # c4 = ξ̂^y − ξ^y + A^yᵀȯ, ȯ the object's motion over the step
                s = xi_hat_y[k, i] - xy[i]
                for c in range(ny):
                    s += A_y[c, i] * Odot[b, c]
                c4[i] = s
            if identity:
                JS[:, :] = J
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
                return
            for i in range(n):
                s = 0.0
                for a in range(nu):
                    s += S[i, a] * u[a]
                th[i] += s
                vp[i] = (s + lag[i]) / dts[j] if dts[j] > 0 else 0.0  # the command's velocity
                lag[i] = 0.0

    @njit(cache=True, nogil=True)
    def rollout_serial(j0, j1, end_state, theta0, prior, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                       W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, Wx_step, cons, theta, X, H, failed, codes, n_active, iters):
        """The rollout of every context, one after the other on the calling thread."""
        for b in range(O.shape[0]):
            rollout_context(b, j0, j1, end_state, theta0, prior, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                             W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, Wx_step, cons, theta, X, H, failed, codes, n_active, iters)


def available() -> bool:
    """Whether the compiled kernel can be used (numba imports)."""
    return compiled.available()


def compiled_yet() -> bool:
    """Whether the rollout kernel is compiled or loaded in this process (False: the next call
    loads it from numba's cache or, on an installation's first run, compiles it)."""
    return available() and bool(rollout_serial.signatures)


_POOL: list = []  # the threads a batch is spread over, started at the first batch
_POOL_LOCK = threading.Lock()


def threads() -> int:
    """The threads a batch is spread over: numba's thread count (``NUMBA_NUM_THREADS``, by default
    the cores this process may run on)."""
    import numba
    return max(1, int(numba.config.NUMBA_NUM_THREADS))


def _pool() -> ThreadPoolExecutor:
    with _POOL_LOCK:
        if not _POOL:
            _POOL.append(ThreadPoolExecutor(threads(), thread_name_prefix="pbdqp-rollout"))
        return _POOL[0]


def chunks(B: int, workers: int) -> list[slice]:
    """The contexts 0 … B − 1 in contiguous slices for ``workers`` threads: four per thread (an idle
    thread takes the next, so a slow context does not leave the other threads waiting), none empty."""
    bounds = np.linspace(0, B, min(B, 4 * workers) + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def rollout_contexts(tg, weights, tree, start, O, parallel: bool | None = None, constraints=None, Odot=None, index=None):
    """θ (B, T, n), x (B, T, 3h), H (B, T), active rows (B, T − 1) and solver iterations (B, T − 1)
    of the rollout of the contexts O (B, 3h): the analytic step, or with ``constraints`` (the arrays of
    :func:`constraint_arrays`) the dual active-set QP of every step.

    Parameters
    ----------
    tg : Targets of the skill; weights : StepWeights (its decision space gives S)
    tree : KinematicTree of the robot; start : (n,) posture at t_0, radians
    O : (B, 3 n_hands · P) the frames' origins for each hand, metres (P = 1: the object's
        position per hand); tg is posed in the frames' rotations (:meth:`Targets.posed`)
    parallel : spread the contexts over the cores, by threads running the serial kernel (default:
        when B > 1; :func:`threads` of them)
    Odot : (B, 3 n_hands · P) the origins' motion per step ȯ, metres (default 0, as in the paper)
    index : (B,) the contexts' numbers in error messages (default 0 … B − 1)

    Raises
    ------
    NotPositiveDefiniteError
        A step matrix was not positive definite; the message names the context and the step.
    InfeasibleStepError
        A step's constraints could not all be met (or the QP hit its iteration limit); the message
        names the context and the step.
    """
    O = kernel_array(O, float)
    Odot = np.zeros_like(O) if Odot is None else kernel_array(np.broadcast_to(Odot, O.shape), float)
    B, T, n, nh3 = O.shape[0], tg.T, len(start), tg.A["x"].shape[0]
    if constraints is None:  # no rows: the analytic step
        constraints = no_constraints(n, nh3, weights.S.shape[1], T - 1)
    theta, X, H = np.empty((B, T, n)), np.empty((B, T, nh3)), np.empty((B, T))
    failed, codes = np.full(B, -1, dtype=np.int64), np.zeros(B, dtype=np.int64)
    n_active, iters = np.zeros((B, T - 1), dtype=np.int64), np.zeros((B, T - 1), dtype=np.int64)
    args = (kernel_array(start, float), np.zeros((2, n)))
    shared = (tree.arrays(), *skill_arrays(tg, weights), constraints)

    def run(b: slice) -> None:  # the contexts b: their rows of the inputs and outputs (C-contiguous views)
        rollout_serial(0, T - 1, True, *args, O[b], Odot[b], *shared, theta[b], X[b], H[b], failed[b], codes[b],
                       n_active[b], iters[b])

    workers = threads() if (B > 1 if parallel is None else parallel) else 1
    if workers > 1 and B > 1:
        list(_pool().map(run, chunks(B, workers)))  # list(): a failed thread's error is raised here
    else:
        run(slice(0, B))
    if np.any(failed >= 0):
        b = int(np.argmax(failed >= 0))
        raise failure(f"context {b if index is None else int(index[b])}, step {int(failed[b])} of {T - 1}", int(codes[b]))
    return theta, X, H, n_active, iters


def skill_arrays(tg, weights, steps=None):
    """The kernel's arguments from the skill: latent bases and means, S, ξ̂ and W per step (of the
    metric H), and the step weights (P_const, WM_θ, W_hand, A^zᵀW^y, W^x: the controller's, which
    may differ from H's, :mod:`pbdqp.control.agreement`); ``steps`` = (k0, k1, a0, a1) gives instead two rows, the targets interpolated at
    the fractional steps k0 + a0 and k1 + a1 (linear in ξ̂ and W, as the weights are)."""
    arrays = (tg.xi_hat["theta"], tg.xi_hat["x"], tg.xi_hat["y"], tg.W["theta"], tg.W["x"], tg.W["y"],
              weights.P_const, weights.WM_theta, weights.W_hand, weights.AzW_y, weights.W_x)
    if steps is not None:
        k0, k1, a0, a1 = steps
        T = tg.T

        def at(arr, k, a):
            return arr[k] if a == 0 or k + 1 >= T else (1 - a) * arr[k] + a * arr[k + 1]
        arrays = tuple(np.stack([at(arr, k0, a0), at(arr, k1, a1)]) for arr in arrays)
    return tuple(kernel_array(a, float) for a in (tg.A["theta"], tg.mean["theta"], tg.A["x"], tg.mean["x"], tg.A["y"], tg.mean["y"],
                                                  weights.S, *arrays))


def failure(where: str, code: int) -> Exception:
    """The error of a failed compiled step ``code`` at ``where``."""
    if code == NOT_PD:
        return NotPositiveDefiniteError(f"{where}: the step matrix W^θ + JᵀW^xJ + (A^zJ)ᵀW^y(A^zJ) is not positive definite")
    return InfeasibleStepError(f"{where}: the constraints cannot all be met ({STATUS[code]})")

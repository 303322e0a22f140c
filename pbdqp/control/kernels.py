"""Compiled rollout (numba): the analytic controller for B contexts × T steps in one call.

The same arithmetic as the numpy paths, written as scalar loops and compiled: the tree's compiled
evaluator (:func:`pbdqp.kinematics.compiled.hand_kinematics`), the step's normal equations of
:func:`pbdqp.qp.lagrange.normal_equations` (:func:`step_normal_equations`, tested equal to it), a
Cholesky solve that reports a non-positive pivot instead of taking its square root, and the metric
H of eq. 12. One context runs serially (:func:`rollout_serial`, no parallel launch: no waiting for
a second core under load); a batch spreads its contexts over the cores (:func:`rollout_parallel`).
"""

from __future__ import annotations

import numpy as np

from ..errors import InfeasibleStepError, NotPositiveDefiniteError
from ..kinematics import compiled
from ..qp.solvers.active_set import NOT_PD, STATUS, TOL

#: iteration limit of the compiled QP of one step
MAX_ITER = 1000

if compiled.available():
    from numba import njit, prange
    from numba.core import types
    from numba.experimental import structref
    from ..kinematics.compiled import hand_kinematics
    from ..qp.solvers.active_set import cholesky_factor, solve_lower, solve_upper
    from ..qp.solvers.active_set import solve as active_set_solve

    @njit(cache=True)
    def quad_diff(v, ref, W):
        """(v − ref)ᵀ W (v − ref) without temporaries (one term of eq. 12)."""
        s = 0.0
        for a in range(v.shape[0]):
            t = 0.0
            for b in range(v.shape[0]):
                t += W[a, b] * (v[b] - ref[b])
            s += (v[a] - ref[a]) * t
        return s

    @njit(cache=True)
    def _project(v, mean, A, out):
        for a in range(A.shape[1]):
            s = 0.0
            for i in range(A.shape[0]):
                s += A[i, a] * (v[i] - mean[i])
            out[a] = s

    @njit(cache=True)
    def _matmul(A, B, out, transpose_a):
        """out = A B, or Aᵀ B when ``transpose_a``, without temporaries."""
        rows, inner = (A.shape[1], A.shape[0]) if transpose_a else (A.shape[0], A.shape[1])
        for i in range(rows):
            for k in range(B.shape[1]):
                s = 0.0
                for m in range(inner):
                    s += (A[m, i] if transpose_a else A[i, m]) * B[m, k]
                out[i, k] = s

    @njit(cache=True)
    def _two_products(A, x, transpose_a, B, y, transpose_b, out):
        """out = op(A) x + op(B) y, op = transpose or not."""
        for i in range(out.shape[0]):
            s = 0.0
            for m in range(x.shape[0]):
                s += (A[m, i] if transpose_a else A[i, m]) * x[m]
            for m in range(y.shape[0]):
                s += (B[m, i] if transpose_b else B[i, m]) * y[m]
            out[i] = s

    @njit(cache=True)
    def step_normal_equations(P_const, WM_theta, W_x, W_hand, AzW_y, Mx, c1, c2, c4, g, WMx, P, q):
        """P, q (written in place) of :func:`pbdqp.qp.lagrange.normal_equations` for one step;
        g (D_x,) and WMx (D_x, n_u) are work arrays."""
        Dx, nu = c2.shape[0], Mx.shape[1]
        _two_products(W_x, c2, True, AzW_y, c4, False, g)  # g = W^x c2 + A^zᵀW^y c4 (W^x symmetric)
        _two_products(WM_theta, c1, True, Mx, g, True, q)  # q = M_θᵀW^θc1 + Mxᵀ g
        _matmul(W_hand, Mx, WMx, False)
        for a in range(nu):
            for bb in range(a, nu):
                s = P_const[a, bb]
                for d in range(Dx):
                    s += Mx[d, a] * WMx[d, bb]
                P[a, bb] = s
                P[bb, a] = s

    @njit(cache=True)
    def cholesky_solve(P, q, L, z, u):
        """Solve P u = q by Cholesky into u; False (u untouched) when a pivot is not positive."""
        n = q.shape[0]
        if not cholesky_factor(P, L, n):
            return False
        solve_lower(L, q, z, n)
        solve_upper(L, z, u, n)
        return True

    @njit(cache=True)
    def _fill_rows(th, x, S, JS, lo, hi, vel, dt, C, dh, Gf, hf, G, h):
        """The rows G u ≤ h of the built-in constraints at θ, the same rows as their ``inequalities``:
        posture bounds lo ≤ θ + S u ≤ hi, step bounds |S u| ≤ vel·dt, hand rows C (x + J̃ S u) ≤ d,
        fixed rows Gf u ≤ hf; an infinite bound (beyond 1e10) gives no row. Returns the row count."""
        n, nu, nh3 = lo.shape[0], S.shape[1], x.shape[0]
        m = 0
        for i in range(n):
            if hi[i] < 1e10:
                for a in range(nu):
                    G[m, a] = S[i, a]
                h[m] = hi[i] - th[i]
                m += 1
            if lo[i] > -1e10:
                for a in range(nu):
                    G[m, a] = -S[i, a]
                h[m] = th[i] - lo[i]
                m += 1
        for i in range(n):
            if vel[i] < 1e10:
                for a in range(nu):
                    G[m, a] = S[i, a]
                    G[m + 1, a] = -S[i, a]
                h[m] = vel[i] * dt
                h[m + 1] = vel[i] * dt
                m += 2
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

    @njit(cache=True)
    def _rollout_context(b, j0, j1, end_state, theta0, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                         W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, cons, theta, X, H, failed, codes, n_active, iters):
        """Context b from theta0 at step j0 to step j1: θ, x, H and the step's records written at
        index j − j0 of the outputs (x and H at j1 only when ``end_state``); the object O[b] moves by
        Odot[b] per step. The step: kinematics, H of eq. 12, the normal equations, the analytic
        solve or the QP, the integration θ + S u."""
        parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors, hand_rotation, held, reference, length = tree
        lo, hi, vel, dts, C, dh, Gf, hf = cons
        n, nj = theta0.shape[0], parent.shape[0]
        nh3, ny = 3 * hand_joint.shape[0] + 3 * held.shape[0], O.shape[1]  # n_x: positions, then orientations
        Dt, Dx, Dy, nu = A_th.shape[1], A_x.shape[1], A_y.shape[1], S.shape[1]
        m = 0
        for i in range(n):
            m += (hi[i] < 1e10) + (lo[i] > -1e10) + 2 * (vel[i] < 1e10)
        m += C.shape[0] + Gf.shape[0]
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
        th = theta0.copy()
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
            _project(th, m_th, A_th, xt)
            _project(x, m_x, A_x, xx)
            _project(y, m_y, A_y, xy)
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
                _matmul(J, S, JS, False)  # J̃ S
            _matmul(A_x, JS, Mx, True)  # Mx = A^xᵀ J̃ S (eq. 6)
            step_normal_equations(P_const[k], WM_theta[k], W_x[k], W_hand[k], AzW_y[k], Mx, c1, c2, c4, g, WMx, P, q)
            if m == 0:
                code = 0 if cholesky_solve(P, q, L, z, u) else NOT_PD
                iters[b, jo] = 1
            else:  # the QP min ½uᵀPu − qᵀu s.t. G u ≤ h (its unconstrained minimiser is the step above)
                _fill_rows(th, x, S, JS, lo, hi, vel, dts[j], C, dh, Gf, hf, G, h)
                for a in range(nu):
                    negq[a] = -q[a]
                code, its = active_set_solve(P, negq, G, h, u, lam, act, L, Y, Sm, Ls, d, r, w, tmp, idx, TOL, MAX_ITER)
                iters[b, jo] = its
                na = 0
                for i in range(m):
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
                s = th[i]
                for a in range(nu):
                    s += S[i, a] * u[a]
                th[i] = s

    @njit(cache=True)
    def rollout_serial(j0, j1, end_state, theta0, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                       W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, cons, theta, X, H, failed, codes, n_active, iters):
        """The rollout of every context, one after the other on the calling thread."""
        for b in range(O.shape[0]):
            _rollout_context(b, j0, j1, end_state, theta0, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                             W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, cons, theta, X, H, failed, codes, n_active, iters)

    @njit(cache=True, parallel=True)
    def rollout_parallel(j0, j1, end_state, theta0, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                         W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, cons, theta, X, H, failed, codes, n_active, iters):
        """The rollout of every context, the contexts spread over the CPU cores."""
        for b in prange(O.shape[0]):
            _rollout_context(b, j0, j1, end_state, theta0, O, Odot, tree, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                             W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, cons, theta, X, H, failed, codes, n_active, iters)


    @structref.register
    class StepArgsType(types.StructRef):
        """numba type of :class:`StepArgs`."""

        def preprocess_fields(self, fields):
            return tuple((name, types.unliteral(t)) for name, t in fields)

    class StepArgs(structref.StructRefProxy):
        """The arguments of one compiled step held by the compiled code: a call passes one object
        instead of some fifty arrays (their unboxing would cost more than the step). The arrays are
        shared with Python: write the posture into ``th`` and read the command from ``theta``."""

    structref.define_proxy(StepArgs, StepArgsType, ["th", "O", "Odot", "tree", "skill", "cons", "theta", "X", "H",
                                                    "failed", "codes", "n_active", "iters"])

    @njit(cache=True)
    def step_from(args, j):
        """One step of context 0 of ``args`` (a :class:`StepArgs`) from its posture ``th`` at step j
        to step j + 1: :func:`_rollout_context` run over one step. False (nothing done) when the
        posture has a value that is not finite."""
        th = args.th
        for i in range(th.shape[0]):
            if not np.isfinite(th[i]):
                return False
        A_th, m_th, A_x, m_x, A_y, m_y, S, xi_th, xi_x, xi_y, W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y = args.skill
        _rollout_context(0, j, j + 1, False, args.th, args.O, args.Odot, args.tree, A_th, m_th, A_x, m_x, A_y, m_y, S,
                         xi_th, xi_x, xi_y, W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y, args.cons,
                         args.theta, args.X, args.H, args.failed, args.codes, args.n_active, args.iters)
        return True


def available() -> bool:
    """Whether the compiled kernel can be used (numba imports)."""
    return compiled.available()


def compiled_yet() -> bool:
    """Whether the rollout kernel is compiled or loaded in this process (False: the next call
    loads it from numba's cache or, on an installation's first run, compiles it)."""
    return available() and bool(rollout_serial.signatures) and bool(rollout_parallel.signatures)


def constraint_arrays(constraints, robot, n_u: int, dt):
    """The built-in constraints as the kernel's arrays, through their public protocol
    (``posture_bounds``, ``step_bounds``, ``hand_rows``, ``fixed_rows``), or None when one of them
    gives none (or more than one) of these: it then needs the Python path.

    Returns (lo, hi, vel, dt, C, d, Gf, hf): joint bounds (n,) (±inf: none), step bounds (n,) rad/s
    (inf: none), dt (T − 1,) seconds, hand rows C (m_h, 3 n_hands) and d (m_h,), fixed rows Gf (m_f, n_u)
    and hf (m_f,); several constraints of one kind are intersected or stacked.
    """
    n, nh3 = robot.n_joints, robot.n_x
    lo, hi, vel = np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf)
    C, d, Gf, hf = [np.zeros((0, nh3))], [np.zeros(0)], [np.zeros((0, n_u))], [np.zeros(0)]
    for c in constraints:
        kinds = 0
        box = c.posture_bounds(robot)
        if box is not None:
            lo, hi, kinds = np.maximum(lo, box[0]), np.minimum(hi, box[1]), kinds + 1
        step = c.step_bounds(robot)
        if step is not None:
            vel, kinds = np.minimum(vel, step), kinds + 1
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
                 (lo, hi, vel, dt, np.vstack(C), np.concatenate(d), np.vstack(Gf), np.concatenate(hf)))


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
    parallel : spread the contexts over the cores (default: when B > 1)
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
    O = np.ascontiguousarray(O, dtype=float)
    Odot = np.zeros_like(O) if Odot is None else np.ascontiguousarray(np.broadcast_to(Odot, O.shape), dtype=float)
    B, T, n, nh3 = O.shape[0], tg.T, len(start), tg.A["x"].shape[0]
    if constraints is None:  # no rows: the analytic step
        constraints = no_constraints(n, nh3, weights.S.shape[1], T - 1)
    theta, X, H = np.empty((B, T, n)), np.empty((B, T, nh3)), np.empty((B, T))
    failed, codes = np.full(B, -1, dtype=np.int64), np.zeros(B, dtype=np.int64)
    n_active, iters = np.zeros((B, T - 1), dtype=np.int64), np.zeros((B, T - 1), dtype=np.int64)
    run = rollout_parallel if (B > 1 if parallel is None else parallel) else rollout_serial
    run(0, T - 1, True, np.ascontiguousarray(start, dtype=float), O, Odot, tree.arrays(), *skill_arrays(tg, weights),
        constraints, theta, X, H, failed, codes, n_active, iters)
    if np.any(failed >= 0):
        b = int(np.argmax(failed >= 0))
        raise failure(f"context {b if index is None else int(index[b])}, step {int(failed[b])} of {T - 1}", int(codes[b]))
    return theta, X, H, n_active, iters


def no_constraints(n: int, nh3: int, n_u: int, steps: int):
    """The kernel's constraint arrays of no constraint at all (no rows: the analytic step)."""
    return (np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf), np.zeros(steps),
            np.zeros((0, nh3)), np.zeros(0), np.zeros((0, n_u)), np.zeros(0))


def skill_arrays(tg, weights, steps=None):
    """The kernel's arguments from the skill: latent bases and means, S, ξ̂ and W per step, and the
    step weights; ``steps`` = (k0, k1, a0, a1) gives instead two rows, the targets interpolated at
    the fractional steps k0 + a0 and k1 + a1 (linear in ξ̂ and W, as the weights are)."""
    arrays = (tg.xi_hat["theta"], tg.xi_hat["x"], tg.xi_hat["y"], tg.W["theta"], tg.W["x"], tg.W["y"],
              weights.P_const, weights.WM_theta, weights.W_hand, weights.AzW_y)
    if steps is not None:
        k0, k1, a0, a1 = steps
        T = tg.T

        def at(arr, k, a):
            return arr[k] if a == 0 or k + 1 >= T else (1 - a) * arr[k] + a * arr[k + 1]
        arrays = tuple(np.ascontiguousarray(np.stack([at(arr, k0, a0), at(arr, k1, a1)])) for arr in arrays)
    return (tg.A["theta"], tg.mean["theta"], tg.A["x"], tg.mean["x"], tg.A["y"], tg.mean["y"],
            np.ascontiguousarray(weights.S), *arrays)


def failure(where: str, code: int) -> Exception:
    """The error of a failed compiled step ``code`` at ``where``."""
    if code == NOT_PD:
        return NotPositiveDefiniteError(f"{where}: the step matrix W^θ + JᵀW^xJ + (A^zJ)ᵀW^y(A^zJ) is not positive definite")
    return InfeasibleStepError(f"{where}: the constraints cannot all be met ({STATUS[code]})")


class CompiledStep:
    """One step of the rollout kernel from a measured posture: the compiled tick of
    :class:`pbdqp.Controller` (the same compiled code as :func:`rollout_contexts`, run from step j
    to j + 1 instead of from 0 to T − 1).

    Parameters
    ----------
    tg, weights, tree : as :func:`rollout_contexts`
    constraints : arrays of :func:`constraint_arrays` (None: none); their dt is set per call
    """

    def __init__(self, tg, weights, tree, constraints=None):
        n, nh3, ny, T = weights.S.shape[0], tg.A["x"].shape[0], tg.A["y"].shape[0], tg.T
        self.T = T
        self.tree = tree.arrays()
        self.skill = skill_arrays(tg, weights)
        self.tg, self.weights = tg, weights
        lo, hi, vel, _, C, d, Gf, hf = no_constraints(n, nh3, weights.S.shape[1], T - 1) if constraints is None else constraints
        self.dts = np.zeros(T - 1)
        self.cons = (lo, hi, vel, self.dts, C, d, Gf, hf)
        self.O, self.Odot, self.th = np.empty((1, ny)), np.empty((1, ny)), np.empty(n)
        self.theta, self.X, self.H = np.empty((1, 2, n)), np.empty((1, 2, nh3)), np.empty((1, 2))
        self.failed, self.codes = np.full(1, -1, dtype=np.int64), np.zeros(1, dtype=np.int64)
        self.n_active, self.iters = np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1), dtype=np.int64)
        self.outputs = (self.theta, self.X, self.H, self.failed, self.codes, self.n_active, self.iters)
        self.args = StepArgs(self.th, self.O, self.Odot, self.tree, self.skill, self.cons, *self.outputs)

    def __call__(self, o, odot, j: float, k: float, dt: float):
        """The command (n,) of the step from the posture written in ``self.th`` at the (fractional)
        step j towards step k, with H at that posture against step j's targets, the solver iterations
        and the active rows: returns (command, H, iterations, n_active), or None when the posture is
        not finite; a failed step raises as :func:`rollout_contexts`."""
        self.O[0], self.Odot[0] = o, odot
        j0, k0 = int(j + 1e-12), int(k + 1e-12)
        a0, a1 = j - j0, k - k0
        self.failed[0] = -1
        if a0 < 1e-12 and a1 < 1e-12 and k0 == j0 + 1:
            self.dts[j0] = dt
            if not step_from(self.args, j0):
                return None
        else:
            if not np.isfinite(self.th).all():
                return None  # between whole steps: the two steps' targets interpolated
            arrays = skill_arrays(self.tg, self.weights, (j0, k0, a0 if a0 >= 1e-12 else 0, a1 if a1 >= 1e-12 else 0))
            self.dts[0] = dt
            rollout_serial(0, 1, False, self.th, self.O, self.Odot, self.tree, *arrays, self.cons, *self.outputs)
        if self.failed[0] >= 0:
            raise failure(f"step {round(k)} of {self.T - 1}", int(self.codes[0]))
        return self.theta[0, 1].copy(), float(self.H[0, 0]), int(self.iters[0, 0]), int(self.n_active[0, 0])

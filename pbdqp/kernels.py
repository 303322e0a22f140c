"""Compiled batched rollout (numba): the analytic controller for B contexts × T steps in one call.

The same arithmetic as :func:`pbdqp.batch._rollout` — kinematics of the pinocchio tree (joint
placements and axes from :class:`pbdqp.chain.KinematicChain`), the hoisted normal equations of
:mod:`pbdqp.rollout`, a Cholesky solve — written as scalar loops and compiled, with the contexts
spread over the CPU cores (``prange``). Used by :func:`pbdqp.reproduce_batch` for unconstrained
rollouts; results equal the numpy path to rounding.
"""

from __future__ import annotations

import numpy as np

try:
    import numba
    from numba import njit, prange
except ImportError:  # pragma: no cover - numba is a declared dependency; the numpy path remains
    numba = None


def available() -> bool:
    """Whether the compiled kernel can be used (numba imports)."""
    return numba is not None


def chain_arrays(chain):
    """The kinematic tree of a :class:`KinematicChain` as plain arrays for the kernel."""
    nj = len(chain.joints)
    parent = np.array([js.parent for js in chain.joints], dtype=np.int64)
    R_place = np.array([js.rotation for js in chain.joints], dtype=np.float64).reshape(nj, 3, 3)
    t_place = np.array([js.translation for js in chain.joints], dtype=np.float64).reshape(nj, 3)
    axis = np.array([js.axis for js in chain.joints], dtype=np.float64).reshape(nj, 3)
    revolute = np.array([js.revolute for js in chain.joints], dtype=np.bool_)
    column = np.array([js.column for js in chain.joints], dtype=np.int64)
    fixed = np.array([js.fixed_value for js in chain.joints], dtype=np.float64)
    nh = len(chain.hands)
    hand_joint = np.array([h[0] for h in chain.hands], dtype=np.int64)
    hand_offset = np.array([h[1] for h in chain.hands], dtype=np.float64).reshape(nh, 3)
    depth = max(len(h[2]) for h in chain.hands)
    ancestors = np.full((nh, depth), -1, dtype=np.int64)
    for k, h in enumerate(chain.hands):
        ancestors[k, : len(h[2])] = h[2]
    return parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors


if numba is not None:

    @njit(cache=True, fastmath=False)
    def _kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                    ancestors, R, p, x, J, M, Rj):
        nj = parent.shape[0]
        for k in range(nj):
            q = theta[column[k]] if column[k] >= 0 else fixed[k]
            par = parent[k]
            # Rp @ R_place, pp + Rp @ t
            for a in range(3):
                if par >= 0:
                    s = p[par, a]
                    for b in range(3):
                        s += R[par, a, b] * t_place[k, b]
                    p[k, a] = s
                else:
                    p[k, a] = t_place[k, a]
            for a in range(3):
                for b in range(3):
                    if par >= 0:
                        s = 0.0
                        for c in range(3):
                            s += R[par, a, c] * R_place[k, c, b]
                        M[a, b] = s
                    else:
                        M[a, b] = R_place[k, a, b]
            if revolute[k]:
                ux, uy, uz = axis[k, 0], axis[k, 1], axis[k, 2]
                c, s_ = np.cos(q), np.sin(q)
                C = 1.0 - c
                Rj[0, 0] = c + ux * ux * C
                Rj[0, 1] = ux * uy * C - uz * s_
                Rj[0, 2] = ux * uz * C + uy * s_
                Rj[1, 0] = uy * ux * C + uz * s_
                Rj[1, 1] = c + uy * uy * C
                Rj[1, 2] = uy * uz * C - ux * s_
                Rj[2, 0] = uz * ux * C - uy * s_
                Rj[2, 1] = uz * uy * C + ux * s_
                Rj[2, 2] = c + uz * uz * C
                for a in range(3):
                    for b in range(3):
                        s = 0.0
                        for cc in range(3):
                            s += M[a, cc] * Rj[cc, b]
                        R[k, a, b] = s
            else:
                for a in range(3):
                    s = 0.0
                    for b in range(3):
                        R[k, a, b] = M[a, b]
                        s += M[a, b] * axis[k, b]
                    p[k, a] += s * q
        nh = hand_joint.shape[0]
        J[:, :] = 0.0
        for h in range(nh):
            j = hand_joint[h]
            for a in range(3):
                s = p[j, a]
                for b in range(3):
                    s += R[j, a, b] * hand_offset[h, b]
                x[3 * h + a] = s
            for i in range(ancestors.shape[1]):
                k = ancestors[h, i]
                if k < 0 or column[k] < 0:
                    continue
                w0 = R[k, 0, 0] * axis[k, 0] + R[k, 0, 1] * axis[k, 1] + R[k, 0, 2] * axis[k, 2]
                w1 = R[k, 1, 0] * axis[k, 0] + R[k, 1, 1] * axis[k, 1] + R[k, 1, 2] * axis[k, 2]
                w2 = R[k, 2, 0] * axis[k, 0] + R[k, 2, 1] * axis[k, 1] + R[k, 2, 2] * axis[k, 2]
                col = column[k]
                if revolute[k]:
                    r0 = x[3 * h] - p[k, 0]
                    r1 = x[3 * h + 1] - p[k, 1]
                    r2 = x[3 * h + 2] - p[k, 2]
                    J[3 * h, col] = w1 * r2 - w2 * r1
                    J[3 * h + 1, col] = w2 * r0 - w0 * r2
                    J[3 * h + 2, col] = w0 * r1 - w1 * r0
                else:
                    J[3 * h, col] = w0
                    J[3 * h + 1, col] = w1
                    J[3 * h + 2, col] = w2

    @njit(cache=True)
    def _quad_diff(v, ref, W):
        """(v − ref)ᵀ W (v − ref) without temporaries."""
        s = 0.0
        for a in range(v.shape[0]):
            t = 0.0
            for b in range(v.shape[0]):
                t += W[a, b] * (v[b] - ref[b])
            s += (v[a] - ref[a]) * t
        return s

    @njit(cache=True)
    def _diff(a, b, out):
        for i in range(a.shape[0]):
            out[i] = a[i] - b[i]

    @njit(cache=True)
    def _project(v, mean, A, out):
        for a in range(A.shape[1]):
            s = 0.0
            for i in range(A.shape[0]):
                s += A[i, a] * (v[i] - mean[i])
            out[a] = s

    @njit(cache=True, parallel=True)
    def rollout(theta0, O, chain, A_th, m_th, A_x, m_x, A_y, m_y, S, xi_hat_th, xi_hat_x, xi_hat_y,
                W_th, W_x, W_y, P_const, WM_theta, W_hand, AzW_y):
        """θ (B, T, n), x (B, T, 3h), H (B, T) of the analytic rollout of B contexts."""
        parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors = chain
        B = O.shape[0]
        T = xi_hat_th.shape[0]
        n = theta0.shape[0]
        nh3 = O.shape[1]
        nj = parent.shape[0]
        Dt, Dx, Dy, nu = A_th.shape[1], A_x.shape[1], A_y.shape[1], S.shape[1]
        theta = np.empty((B, T, n))
        X = np.empty((B, T, nh3))
        H = np.empty((B, T))
        for b in prange(B):
            R = np.empty((nj, 3, 3))
            p = np.empty((nj, 3))
            x = np.empty(nh3)
            J = np.empty((nh3, n))
            xt, xx, xy = np.empty(Dt), np.empty(Dx), np.empty(Dy)
            y = np.empty(nh3)
            Mx = np.empty((Dx, nu))
            WMx = np.empty((Dx, nu))
            JS = np.empty((nh3, nu))
            P = np.empty((nu, nu))
            q = np.empty(nu)
            g = np.empty(Dx)
            L = np.empty((nu, nu))
            z = np.empty(nu)
            u = np.empty(nu)
            c1, c2, c4 = np.empty(Dt), np.empty(Dx), np.empty(Dy)
            M, Rj = np.empty((3, 3)), np.empty((3, 3))
            th = theta0.copy()
            for j in range(T):
                theta[b, j] = th
                _kinematics(th, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                            ancestors, R, p, x, J, M, Rj)
                X[b, j] = x
                for i in range(nh3):
                    y[i] = x[i] - O[b, i]
                _project(th, m_th, A_th, xt)
                _project(x, m_x, A_x, xx)
                _project(y, m_y, A_y, xy)
                H[b, j] = _quad_diff(xt, xi_hat_th[j], W_th[j]) + _quad_diff(xx, xi_hat_x[j], W_x[j]) + _quad_diff(xy, xi_hat_y[j], W_y[j])
                if j == T - 1:
                    break
                k = j + 1
                _diff(xi_hat_th[k], xt, c1)
                _diff(xi_hat_x[k], xx, c2)
                _diff(xi_hat_y[k], xy, c4)
                for i in range(nh3):  # J S
                    for a in range(nu):
                        s = 0.0
                        for c in range(n):
                            s += J[i, c] * S[c, a]
                        JS[i, a] = s
                for d in range(Dx):  # Mx = A_xᵀ J S
                    for a in range(nu):
                        s = 0.0
                        for i in range(nh3):
                            s += A_x[i, d] * JS[i, a]
                        Mx[d, a] = s
                for d in range(Dx):  # g = W_x c2 + A^zᵀW^y c4
                    s = 0.0
                    for e in range(Dx):
                        s += W_x[k, e, d] * c2[e]
                    for e in range(Dy):
                        s += AzW_y[k, d, e] * c4[e]
                    g[d] = s
                for d in range(Dx):  # W_hand Mx
                    for a in range(nu):
                        s = 0.0
                        for e in range(Dx):
                            s += W_hand[k, d, e] * Mx[e, a]
                        WMx[d, a] = s
                for a in range(nu):
                    s = 0.0
                    for d in range(Dt):
                        s += WM_theta[k, d, a] * c1[d]
                    for d in range(Dx):
                        s += Mx[d, a] * g[d]
                    q[a] = s
                    for bb in range(a, nu):
                        s = P_const[k, a, bb]
                        for d in range(Dx):
                            s += Mx[d, a] * WMx[d, bb]
                        P[a, bb] = s
                        P[bb, a] = s
                for a in range(nu):  # Cholesky P = L Lᵀ and two substitutions
                    s = P[a, a]
                    for c in range(a):
                        s -= L[a, c] * L[a, c]
                    d = np.sqrt(s)
                    L[a, a] = d
                    for r_ in range(a + 1, nu):
                        s = P[r_, a]
                        for c in range(a):
                            s -= L[r_, c] * L[a, c]
                        L[r_, a] = s / d
                for a in range(nu):
                    s = q[a]
                    for c in range(a):
                        s -= L[a, c] * z[c]
                    z[a] = s / L[a, a]
                for a in range(nu - 1, -1, -1):
                    s = z[a]
                    for c in range(a + 1, nu):
                        s -= L[c, a] * u[c]
                    u[a] = s / L[a, a]
                for i in range(n):
                    s = th[i]
                    for a in range(nu):
                        s += S[i, a] * u[a]
                    th[i] = s
        return theta, X, H


def rollout_contexts(tg, consts, chain, start, O):
    """θ (B, T, n), x (B, T, 3h), H (B, T) of the analytic rollout from posture ``start`` for the
    contexts O (B, 3h), with the skill's targets ``tg`` and hoisted products ``consts``."""
    return rollout(np.ascontiguousarray(start, dtype=float), np.ascontiguousarray(O, dtype=float), chain_arrays(chain),
                   tg.A["theta"], tg.mean["theta"], tg.A["x"], tg.mean["x"], tg.A["y"], tg.mean["y"],
                   np.ascontiguousarray(consts.S), tg.xi_hat["theta"], tg.xi_hat["x"], tg.xi_hat["y"],
                   tg.W["theta"], tg.W["x"], tg.W["y"], consts.P_const, consts.WM_theta, consts.W_hand, consts.AzW_y)

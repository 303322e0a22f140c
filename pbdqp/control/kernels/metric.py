"""The imitation metric H of eq. 12, compiled (numba): its value at one posture against the targets
at a fractional phase (:func:`step_metric`, what the rollout writes at every step), and at every
posture of a reproduction once it has run (:func:`posture_metric`, what :func:`pbdqp.reproduce`
computes when its ``H`` is first read: the rollout itself leaves it out).

This module holds compiled code only (numba's cache of a function is keyed by its file).
"""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled

if compiled.available():
    from numba import njit

    from .algebra import project, quad_diff
    from .phase import blend_blocks, blend_rows, split

    @njit(**compiled.IN_PLACE)
    def step_metric(xt, xx, xy, j, a, xi_hat_th, xi_hat_x, xi_hat_y, W_th, W_x, W_y, bx_th, bx_x, bx_y, bW_th, bW_x, bW_y):
        """H of eq. 12 of the latent coordinates ξ^θ = xt, ξ^x = xx, ξ^y = xy of one posture against
        ξ̂ (xi_hat_*, (T, D)) and W (W_*, (T, D, D)) at the phase j + a (a whole step j, a of the way
        to j + 1: ξ̂ and W interpolated linearly into the work arrays bx_*, bW_*)."""
        if a == 0.0:
            return quad_diff(xt, xi_hat_th[j], W_th[j]) + quad_diff(xx, xi_hat_x[j], W_x[j]) + quad_diff(xy, xi_hat_y[j], W_y[j])
        blend_rows(xi_hat_th, j, a, bx_th)
        blend_rows(xi_hat_x, j, a, bx_x)
        blend_rows(xi_hat_y, j, a, bx_y)
        blend_blocks(W_th, j, a, bW_th)
        blend_blocks(W_x, j, a, bW_x)
        blend_blocks(W_y, j, a, bW_y)
        return quad_diff(xt, bx_th, bW_th) + quad_diff(xx, bx_x, bW_x) + quad_diff(xy, bx_y, bW_y)

    @njit(cache=True, error_model="numpy", nogil=True)
    def posture_metric(theta, X, O, phases, A_th, m_th, A_x, m_x, A_y, m_y, xi_hat_th, xi_hat_x, xi_hat_y, W_th, W_x, W_y, H):
        """H (N,) ← eq. 12 at the postures θ (N, n) with hands x (N, n_x), the frames' origins O
        (n_y,) (y = E x − o, one block per frame, as the rollout forms it) and each posture's phase
        (N,) (a skill step, fractional between whole steps), against the targets ξ̂ and W of the
        rollout (:func:`pbdqp.control.kernels.skill_arrays`: posed in the frames' rotations)."""
        nh3, ny = X.shape[1], O.shape[0]
        Dt, Dx, Dy = A_th.shape[1], A_x.shape[1], A_y.shape[1]
        last = W_th.shape[0] - 1
        xt, xx, xy, y = np.empty(Dt), np.empty(Dx), np.empty(Dy), np.empty(ny)
        bx_th, bx_x, bx_y = np.empty(Dt), np.empty(Dx), np.empty(Dy)
        bW_th, bW_x, bW_y = np.empty((Dt, Dt)), np.empty((Dx, Dx)), np.empty((Dy, Dy))
        for jo in range(theta.shape[0]):
            for f in range(ny // nh3):
                for i in range(nh3):
                    y[f * nh3 + i] = X[jo, i] - O[f * nh3 + i]
            project(theta[jo], m_th, A_th, xt)
            project(X[jo], m_x, A_x, xx)
            project(y, m_y, A_y, xy)
            j, a = split(phases[jo], last)
            H[jo] = step_metric(xt, xx, xy, j, a, xi_hat_th, xi_hat_x, xi_hat_y, W_th, W_x, W_y, bx_th, bx_x, bx_y, bW_th, bW_x, bW_y)

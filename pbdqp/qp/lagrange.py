"""The paper's closed-form optimal controller (VI-C): the reference every QP backend must match."""

from __future__ import annotations

import numpy as np

from ..rollout import cholesky_solve


def lagrange_step(J, Az, c1, c2, c4, W_theta, W_x, W_y) -> np.ndarray:
    """ξ̇^θ = (W^θ + JᵀW^xJ + (A^zJ)ᵀW^y(A^zJ))⁻¹ (W^θc1 + JᵀW^xc2 + (A^zJ)ᵀW^yc4)  (VI-C).

    Solved by a Cholesky factorisation of the (symmetric positive definite) left-hand matrix, never
    by an explicit inverse.

    Parameters
    ----------
    J : (D_x, D_θ) latent Jacobian (eq. 6); Az : (D_y, D_x) (eq. 7)
    c1 : (D_θ,), c2 : (D_x,), c4 : (D_y,) = c3 + A^y⁺ ȯ
    W_theta, W_x, W_y : (D, D) symmetric positive (semi)definite weights, W_theta definite

    Returns
    -------
    u : (D_θ,) the latent joint-angle velocity ξ̇^θ (per time step)
    """
    J, Az = np.asarray(J, float), np.asarray(Az, float)
    if J.ndim != 2 or Az.ndim != 2 or Az.shape[1] != J.shape[0]:
        raise ValueError(f"J must be (D_x, D_θ) and Az (D_y, D_x), got {J.shape} and {Az.shape}")
    D_x, D_t = J.shape
    D_y = Az.shape[0]
    for name, v, d in (("c1", c1, D_t), ("c2", c2, D_x), ("c4", c4, D_y)):
        if np.shape(v) != (d,):
            raise ValueError(f"{name} must have shape ({d},), got {np.shape(v)}")
    for name, W, d in (("W_theta", W_theta, D_t), ("W_x", W_x, D_x), ("W_y", W_y, D_y)):
        if np.shape(W) != (d, d):
            raise ValueError(f"{name} must have shape ({d}, {d}), got {np.shape(W)}")
    AzJ = Az @ J
    P = W_theta + J.T @ W_x @ J + AzJ.T @ W_y @ AzJ
    b = W_theta @ c1 + J.T @ (W_x @ c2) + AzJ.T @ (W_y @ c4)
    return cholesky_solve(P, b)

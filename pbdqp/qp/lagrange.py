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
    AzJ = Az @ J
    P = W_theta + J.T @ W_x @ J + AzJ.T @ W_y @ AzJ
    b = W_theta @ c1 + J.T @ (W_x @ c2) + AzJ.T @ (W_y @ c4)
    return cholesky_solve(P, b)

"""The per-step arithmetic of the paper's controller with everything that depends only on t hoisted.

For the tasks of eq. 13 the step's normal equations are P u = b with
P = M_θᵀW^θM_θ + Mₓᵀ(W^x + A^zᵀW^yA^z)Mₓ (+ damping), b = M_θᵀW^θc1 + Mₓᵀ(W^xc2 + A^zᵀW^yc4),
where M_θ = A^θᵀS is constant and Mₓ = A^xᵀJ̃S is the latent Jacobian (eq. 6). The merged hand weight
and every other t-only product are computed once per skill and reused by :func:`pbdqp.reproduce`
and :func:`pbdqp.reproduce_batch`.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack


class RolloutConstants:
    """t-only products of a skill's targets for one decision space.

    Attributes
    ----------
    S : (n_joints, n_u) input map θ̇ = S u
    P_const : (T, n_u, n_u) M_θᵀW^θM_θ (+ damping NᵀN in the joint space)
    WM_theta : (T, D_θ, n_u) W^θ M_θ (so that c1 @ WM_theta[j] = M_θᵀW^θc1)
    W_hand : (T, D_x, D_x) W^x + A^zᵀ W^y A^z
    AzW_y : (T, D_x, D_y) A^zᵀ W^y
    """

    def __init__(self, tg, n_joints: int, space: str, damping: float):
        A_th = tg.A["theta"]
        self.space = space
        self.S = A_th if space == "latent" else np.eye(n_joints)
        self.M_theta = A_th.T @ self.S
        self.WM_theta = tg.W["theta"] @ self.M_theta
        self.P_const = self.M_theta.T @ self.WM_theta  # (T, n_u, n_u)
        self.damping = float(damping) if space == "joint" else 0.0
        if self.damping > 0:
            N = (np.eye(n_joints) - A_th @ A_th.T) @ self.S
            self.P_const = self.P_const + self.damping * (N.T @ N)[None]
        self.AzW_y = np.swapaxes(tg.W["y"] @ tg.Az, 1, 2)  # (A^zᵀ W^y) = (W^y A^z)ᵀ
        self.W_hand = tg.W["x"] + self.AzW_y @ tg.Az
        self.W_x = tg.W["x"]
        self.A_x = tg.A["x"]

    def hand_map(self, J_tilde: np.ndarray) -> np.ndarray:
        """Mₓ = A^xᵀ J̃ S for one (3h, n) or a batch (B, 3h, n) of hand Jacobians."""
        M = self.A_x.T @ J_tilde
        return M if self.space == "joint" else M @ self.S

    def normal_equations(self, j: int, Mx: np.ndarray, c1, c2, c4):
        """(P, b) of the step's normal equations P u = b (single context: Mx (D_x, n_u))."""
        P = self.P_const[j] + Mx.T @ (self.W_hand[j] @ Mx)
        b = c1 @ self.WM_theta[j] + (c2 @ self.W_x[j] + c4 @ self.AzW_y[j].T) @ Mx
        return P, b


def cholesky_solve(P: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve P u = b for a symmetric positive definite P by Cholesky (LAPACK dposv).

    Raises
    ------
    ValueError
        P is not positive definite.
    """
    _, u, info = lapack.dposv(P, b)
    if info != 0:
        raise ValueError("the controller's matrix W^θ + JᵀW^xJ + (A^zJ)ᵀW^y(A^zJ) is not positive definite")
    return u

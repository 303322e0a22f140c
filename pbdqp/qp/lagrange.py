"""The step's normal equations, written once (paper VI-C), and their Cholesky solve.

For the tasks of eq. 13 (and the joint space's task on the undemonstrated directions) a step's cost is
Σ (M_i u − c_i)ᵀ W_i (M_i u − c_i) with M_θ = A^θᵀS, Mₓ = A^xᵀJ̃S (eq. 6) and A^zMₓ (eq. 7), and in
the joint space N = (I − A^θA^θᵀ)S with c0 = (I − A^θA^θᵀ)(θ̄ − θ_{j−1}) (:class:`pbdqp.qp.tasks.DampingTask`:
those directions held at the demonstrations' mean posture θ̄), so its minimiser solves P u = b with

    P = M_θᵀW^θM_θ + w NᵀN + Mₓᵀ(W^x + A^zᵀW^yA^z)Mₓ,
    b = M_θᵀW^θc1 + w Nᵀ(θ̄ − θ_{j−1}) + Mₓᵀ(W^x c2 + A^zᵀW^y c4)

(Nᵀ c0 = Nᵀ(θ̄ − θ_{j−1}): I − A^θA^θᵀ is a projector).

Everything but Mₓ and the c's depends on t only: :class:`StepWeights` computes it once per skill.
:func:`normal_equations` takes an optional leading batch axis; every path (the paper's
:func:`lagrange_step`, the greedy controller, the batched rollout; the compiled kernel is tested
equal) builds its step from it.
"""

from __future__ import annotations

import numpy as np
import qpsolvers
from scipy.linalg import lapack

from ..errors import NotPositiveDefiniteError
from .space import DecisionSpace


def normal_equations(P_const, WM_theta, W_x, W_hand, AzW_y, Mx, c1, c2, c4, homing=None, offset=None):
    """(P, b) of a step's normal equations P u = b (module docstring).

    Parameters
    ----------
    P_const : (n_u, n_u) M_θᵀW^θM_θ (+ w NᵀN); WM_theta : (D_θ, n_u) W^θM_θ
    W_x : (D_x, D_x); W_hand : (D_x, D_x) W^x + A^zᵀW^yA^z; AzW_y : (D_x, D_y) A^zᵀW^y
    Mx : (..., D_x, n_u) latent hand map; c1 : (..., D_θ); c2 : (..., D_x); c4 : (..., D_y)
    homing : (n_u, n_joints) w Nᵀ (:attr:`StepWeights.homing`), or None (the latent space)
    offset : (..., n_joints) θ̄ − θ_{j−1}, radians (with ``homing``)

    Returns
    -------
    P : (..., n_u, n_u), b : (..., n_u)
    """
    MxT = np.swapaxes(Mx, -1, -2)
    P = P_const + MxT @ (W_hand @ Mx)
    g = c2 @ W_x + c4 @ AzW_y.T  # W^x c2 + A^zᵀW^y c4 (W^x symmetric)
    b = c1 @ WM_theta + (MxT @ g[..., None])[..., 0]
    if homing is not None:
        b = b + offset @ homing.T
    return P, b


def step_qp(P, b, G=None, h=None, A=None, beq=None) -> qpsolvers.Problem:
    """The step's QP of the normal equations P u = b (:func:`normal_equations`): min ½uᵀ(2P)u − (2b)ᵀu
    subject to G u ≤ h and A u = beq — the form every backend is given (the one home of that
    factor 2: the cost of eq. 13 is the sum of squares whose gradient is 2(Pu − b))."""
    return qpsolvers.Problem(2.0 * P, -2.0 * b, G, h, A, beq)


def hand_factor(W_hand, A_x):
    """R A^xᵀ (..., D_x, n_x) with Rᵀ R = W_hand (..., D_x, D_x), A^x (n_x, D_x): with
    K = R A^xᵀ J̃ S = R Mₓ, the hand term of P is Mₓᵀ W_hand Mₓ = Kᵀ K — the compiled step's form
    of :func:`normal_equations` (one product of the step fewer; tested equal to it). R = Λ^½ Vᵀ from
    the symmetric eigendecomposition W_hand = V Λ Vᵀ (W_hand, a sum of precisions, is positive
    semidefinite: an eigenvalue below 0 by round-off counts as 0)."""
    lam, V = np.linalg.eigh(W_hand)
    return (np.sqrt(np.maximum(lam, 0.0))[..., :, None] * np.swapaxes(V, -1, -2)) @ np.asarray(A_x).T


class StepWeights:
    """The t-only products of a skill's targets for one decision space (computed once per skill).

    Parameters
    ----------
    tg : pbdqp.control.metric.Targets
    space : DecisionSpace

    Attributes
    ----------
    space : DecisionSpace
    P_const : (T, n_u, n_u) M_θᵀW^θM_θ + w NᵀN
    homing : (n_u, n_joints) w g Nᵀ with N = (I − A^θA^θᵀ)S and g the space's homing, so that b gains homing (θ̄ − θ_{j−1})
        (the undemonstrated directions held at the mean posture θ̄, :class:`pbdqp.qp.tasks.DampingTask`);
        None without a damping or a homing (the latent space)
    theta_mean : (n_joints,) θ̄, the PCA mean of θ
    WM_theta : (T, D_θ, n_u) W^θM_θ (so that c1 @ WM_theta[j] = M_θᵀW^θc1)
    W_x : (T, D_x, D_x); W_hand : (T, D_x, D_x) W^x + A^zᵀW^yA^z; AzW_y : (T, D_x, D_y) A^zᵀW^y
    RA_hand : (T, D_x, n_x) :func:`hand_factor` of W_hand (made at its first use: the compiled step's)
    xi_hat : dict name → (T, D), the ξ̂ the step tracks (c1 = ξ̂^θ_j − ξ^θ, c2, c4 from it): the
        targets' own (the controller's, :func:`pbdqp.control.agreement.agreed_targets`, which may
        differ from the metric's at the moments of agreement)
    """

    def __init__(self, tg, space: DecisionSpace):
        self.space = space
        self.xi_hat = tg.xi_hat
        self.A_x = tg.A["x"]
        M_theta = tg.A["theta"].T @ space.S
        self.WM_theta = tg.W["theta"] @ M_theta
        self.P_const = M_theta.T @ self.WM_theta
        self.theta_mean = tg.mean["theta"]
        self.homing = None
        if space.damping > 0:
            N = space.null_projector
            if space.homing > 0:
                self.homing = space.damping * space.homing * N.T
            self.P_const = self.P_const + space.damping * (N.T @ N)[None]
        self.AzW_y = np.swapaxes(tg.W["y"] @ tg.Az, 1, 2)  # (A^zᵀ W^y) = (W^y A^z)ᵀ
        self.W_x = tg.W["x"]
        self.W_hand = tg.W["x"] + self.AzW_y @ tg.Az

    @property
    def RA_hand(self) -> np.ndarray:
        """:func:`hand_factor` of W_hand, (T, D_x, n_x), made once."""
        if "_RA_hand" not in self.__dict__:
            self.__dict__["_RA_hand"] = hand_factor(self.W_hand, self.A_x)
        return self.__dict__["_RA_hand"]

    @property
    def S(self) -> np.ndarray:
        """The input map θ̇ = S u of the decision space."""
        return self.space.S

    def hand_map(self, J_tilde: np.ndarray) -> np.ndarray:
        """Mₓ = A^xᵀ J̃ S for one (3h, n) or a batch (B, 3h, n) of hand Jacobians."""
        return self.space.hand_map(self.A_x, J_tilde)

    def normal_equations(self, j: int, Mx, c1, c2, c4, theta):
        """(P, b) of step j from the posture(s) θ_{j−1} ``theta`` (..., n_joints) (:func:`normal_equations`
        with this skill's weights at t_j)."""
        return normal_equations(self.P_const[j], self.WM_theta[j], self.W_x[j], self.W_hand[j], self.AzW_y[j],
                                Mx, c1, c2, c4, self.homing, self.theta_mean - theta)


def step_weights(tg, space: DecisionSpace) -> StepWeights:
    """The :class:`StepWeights` of targets ``tg`` in ``space`` (they depend on the skill only: a
    rollout plan keeps them, :attr:`pbdqp.control.plan.RolloutPlan.weights`)."""
    return StepWeights(tg, space)


def constant_terms(tasks, robot, space: DecisionSpace):
    """(P (n_u, n_u), k (n_u,), K (n_u, n_joints)) of tasks whose residuals are M u − (c0 − C θ) with
    constant M, c0, C, W (:meth:`pbdqp.qp.Task.constant_form`): their part of a step's normal
    equations P u = b is P += Σ MᵀWM, b += k − K θ with k = Σ MᵀW c0, K = Σ MᵀW C — what the compiled
    rollout adds to the learned tasks' (:func:`normal_equations`); None when one of them has no
    constant form (the Python step then builds it from its residual)."""
    n_u, n = space.n_u, robot.n_joints
    P, k, K = np.zeros((n_u, n_u)), np.zeros(n_u), np.zeros((n_u, n))
    for task in tasks:
        form = task.constant_form(robot, space)
        if form is None:
            return None
        M, c0, C, W = form
        MW = M.T @ W
        P += MW @ M
        k += MW @ c0
        K += MW @ C
    return 0.5 * (P + P.T), k, K


def cholesky_solve(P: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve P u = b for symmetric positive definite P (..., n, n), b (..., n) by Cholesky.

    One matrix goes to LAPACK (``dposv``); a batch is factorised column by column, vectorised over
    the batch (for the small n of a step this beats B LAPACK calls).

    Raises
    ------
    NotPositiveDefiniteError
        A pivot is not positive (for a batch, the message names the first such entry).
    """
    if P.ndim == 2:
        _, u, info = lapack.dposv(P, b)
        if info != 0:
            raise NotPositiveDefiniteError("the step matrix W^θ + JᵀW^xJ + (A^zJ)ᵀW^y(A^zJ) is not positive definite")
        return u
    n = P.shape[-1]
    L = np.zeros_like(P)
    for j in range(n):
        s = P[..., j, j] - np.einsum("...k,...k->...", L[..., j, :j], L[..., j, :j])
        if not np.all(s > 0):
            bad = np.argwhere(~(s > 0))[0]
            raise NotPositiveDefiniteError(f"the step matrix of batch entry {tuple(int(i) for i in bad)} is not positive definite")
        d = np.sqrt(s)
        L[..., j, j] = d
        if j + 1 < n:
            L[..., j + 1:, j] = (P[..., j + 1:, j] - np.einsum("...ik,...k->...i", L[..., j + 1:, :j], L[..., j, :j])) / d[..., None]
    z = np.empty_like(b)
    for i in range(n):
        z[..., i] = (b[..., i] - np.einsum("...k,...k->...", L[..., i, :i], z[..., :i])) / L[..., i, i]
    u = np.empty_like(b)
    for i in range(n - 1, -1, -1):
        u[..., i] = (z[..., i] - np.einsum("...k,...k->...", L[..., i + 1:, i], u[..., i + 1:])) / L[..., i, i]
    return u


def lagrange_step(J, Az, c1, c2, c4, W_theta, W_x, W_y) -> np.ndarray:
    """ξ̇^θ = (W^θ + JᵀW^xJ + (A^zJ)ᵀW^y(A^zJ))⁻¹ (W^θc1 + JᵀW^xc2 + (A^zJ)ᵀW^yc4)  (VI-C).

    The paper's closed form: :func:`normal_equations` with M_θ = I and Mₓ = J, solved by a Cholesky
    factorisation, never by an explicit inverse.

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
    W_theta, W_x, W_y = (np.asarray(W, float) for W in (W_theta, W_x, W_y))
    AzW_y = Az.T @ W_y
    P, b = normal_equations(W_theta, W_theta, W_x, W_x + AzW_y @ Az, AzW_y, J,
                            np.asarray(c1, float), np.asarray(c2, float), np.asarray(c4, float))
    return cholesky_solve(P, b)

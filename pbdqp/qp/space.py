"""The decision space of a controller step: what the unknown u is, and how θ moves with it."""

from __future__ import annotations

import numpy as np

from ..learning.latent import latent_jacobian

SPACES = ("latent", "joint")


class DecisionSpace:
    """The unknown u of a step and its input map θ̇ = S u.

    ``"latent"`` (the paper, VI-C): u = ξ̇^θ, S = A^θ (the demonstrated joint subspace).
    ``"joint"``: u = θ̇, S = I; the directions the demonstrations never used are then reachable and
    are damped by ``damping`` (rad⁻²) on ``null_projector`` u.

    Parameters
    ----------
    name : "latent" or "joint"
    A_theta : (n_joints, D_θ) PCA basis of θ (orthonormal columns)
    damping : float ≥ 0, rad⁻² (joint space only; the latent space has no such directions)

    Attributes
    ----------
    S : (n_joints, n_u) input map
    null_projector : (n_joints, n_u) (I − A^θA^θᵀ) S, the part of θ̇ outside the demonstrated subspace
    damping : float, 0 in the latent space
    """

    def __init__(self, name: str, A_theta: np.ndarray, damping: float = 0.0):
        if name not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {name!r}")
        if not damping >= 0:
            raise ValueError(f"damping weight must be ≥ 0, got {damping}")
        self.name = name
        self.A_theta = np.asarray(A_theta, dtype=float)
        n = self.A_theta.shape[0]
        self.S = self.A_theta if name == "latent" else np.eye(n)
        self.null_projector = (np.eye(n) - self.A_theta @ self.A_theta.T) @ self.S
        self.damping = float(damping) if name == "joint" else 0.0

    @property
    def n_u(self) -> int:
        """Size of the unknown u."""
        return self.S.shape[1]

    def hand_map(self, A_x: np.ndarray, J_tilde: np.ndarray) -> np.ndarray:
        """Mₓ = A^xᵀ J̃ S, the latent hand velocity per unit u (J of eq. 6 in the latent space), for
        one (3h, n) or a batch (..., 3h, n) of hand Jacobians → (..., D_x, n_u)."""
        return latent_jacobian(J_tilde, self.S if self.name == "latent" else None, A_x)

    def __repr__(self) -> str:
        return f"DecisionSpace({self.name!r}, n_u={self.n_u}, damping={self.damping:g})"


def decision_space(tg, name: str, damping: float = 0.0) -> DecisionSpace:
    """The :class:`DecisionSpace` of a skill's targets ``tg`` (made once per name and damping, kept
    with the targets)."""
    cache = tg.__dict__.setdefault("_decision_spaces", {})
    key = (name, float(damping))
    if key not in cache:
        cache[key] = DecisionSpace(name, tg.A["theta"], damping)
    return cache[key]

"""The decision space of a controller step: what the unknown u is, and how θ moves with it."""

from __future__ import annotations

import numpy as np

from ..learning.latent import latent_jacobian
from .collisions import Collisions

SPACES = ("latent", "joint")

#: The share of the posture's offset from the demonstrated subspace (θ − θ̄ off the span of A^θ) that a
#: joint-space step takes back (:class:`pbdqp.qp.tasks.DampingTask`; 0 only damps those directions).
#: Measured on the generated scenes (benchmarks/generalisation.py, 50 scenes × 300 pairs per robot):
#: with 0, Baxter met grasp and goal at 76.7 % of inside positions and 48.7 % from starts 0.3 rad
#: away (HOAP-2 75.7 %, iCub 49.0 %); with 1, 98.3 % and 98.0 % (HOAP-2 and iCub 100 %).
HOMING = 1.0


class DecisionSpace:
    """The unknown u of a step and its input map θ̇ = S u.

    ``"latent"`` (the paper, VI-C): u = ξ̇^θ, S = A^θ (the demonstrated joint subspace).
    ``"joint"``: u = θ̇, S = I; the directions the demonstrations never used are then reachable and
    are weighted by ``damping`` (rad⁻²) on ``null_projector`` u, a step taking back ``homing`` of the
    posture's offset in them from the demonstrations' mean (:class:`pbdqp.qp.tasks.DampingTask`).

    Parameters
    ----------
    name : "latent" or "joint"
    A_theta : (n_joints, D_θ) PCA basis of θ (orthonormal columns)
    damping : float ≥ 0, rad⁻² (joint space only; the latent space has no such directions)
    homing : float in [0, 1], the share of the offset a step takes back (joint space only; default
        :data:`HOMING`; 0: those directions only damped)

    Attributes
    ----------
    S : (n_joints, n_u) input map
    null_projector : (n_joints, n_u) (I − A^θA^θᵀ) S, the part of θ̇ outside the demonstrated subspace
    damping : float, 0 in the latent space
    identity : bool, S = I (the joint space)
    two_sided : (2 n_joints, n_u) [S; −S], read-only
    homing : float, 0 in the latent space and without a damping
    """

    def __init__(self, name: str, A_theta: np.ndarray, damping: float = 0.0, homing: float = HOMING):
        if name not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {name!r}")
        if not damping >= 0:
            raise ValueError(f"damping weight must be ≥ 0, got {damping}")
        if not 0 <= homing <= 1:
            raise ValueError(f"homing must lie in [0, 1], got {homing}")
        self.name = name
        self.A_theta = np.asarray(A_theta, dtype=float)
        n = self.A_theta.shape[0]
        self.S = self.A_theta if name == "latent" else np.eye(n)
        self.null_projector = (np.eye(n) - self.A_theta @ self.A_theta.T) @ self.S
        #: whether S is the identity (u = θ̇: the joint space)
        self.identity = name == "joint"
        #: (2 n_joints, n_u) [S; −S], the rows of a two-sided bound on θ (read-only, made once)
        self.two_sided = np.vstack([self.S, -self.S])
        self.two_sided.setflags(write=False)
        self.damping = float(damping) if name == "joint" else 0.0
        self.homing = float(homing) if self.damping > 0 else 0.0

    @property
    def n_u(self) -> int:
        """Size of the unknown u."""
        return self.S.shape[1]

    def hand_map(self, A_x: np.ndarray, J_tilde: np.ndarray) -> np.ndarray:
        """Mₓ = A^xᵀ J̃ S, the latent hand velocity per unit u (J of eq. 6 in the latent space), for
        one (3h, n) or a batch (..., 3h, n) of hand Jacobians → (..., D_x, n_u)."""
        return latent_jacobian(J_tilde, self.S if self.name == "latent" else None, A_x)

    def __repr__(self) -> str:
        return f"DecisionSpace({self.name!r}, n_u={self.n_u}, damping={self.damping:g}, homing={self.homing:g})"


def decision_space(tg, name: str, damping: float = 0.0, homing: float = HOMING) -> DecisionSpace:
    """The :class:`DecisionSpace` of a skill's targets ``tg`` (a rollout plan keeps it:
    :attr:`pbdqp.control.plan.RolloutPlan.decision`)."""
    return DecisionSpace(name, tg.A["theta"], damping, homing)


def homing_of(constraints, homing: float | None = None) -> float:
    """``homing`` when given (a number in [0, 1]), else the homing of a joint-space controller with
    ``constraints``: :data:`HOMING`, or 0 (the
    undemonstrated directions only damped) with distance rows among them
    (:class:`pbdqp.qp.Collisions`): an obstacle must be able to push the arm out of
    the demonstrated postures and keep it out (pulled back, the greedy step failed two of the seven
    convex placements it passes round in tests/control/test_sliding.py)."""
    if homing is not None:
        if isinstance(homing, bool) or not isinstance(homing, (int, float, np.number)) or not 0 <= homing <= 1:
            raise ValueError(f"homing must be a number in [0, 1] (or None), got {homing!r}")
        return float(homing)
    return 0.0 if any(isinstance(c, Collisions) for c in constraints) else HOMING

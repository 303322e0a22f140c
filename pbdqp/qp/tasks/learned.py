"""The learned tasks: the three of eq. 13 (the paper's imitation metric, weights W = Σ̂⁻¹ of the
skill at step j) and the joint space's damping of the directions the demonstrations never used."""

from __future__ import annotations

import numpy as np

from .base import Task


class JointTask(Task):
    """r_θ = ξ̇^θ − c1, c1 = ξ̂^θ_j − ξ^θ_{j−1}, W = W^θ_j (first term of eq. 13)."""

    name = "joint"

    def residual(self, state):
        tg = state.targets
        M = tg.A["theta"].T @ state.S
        return M, tg.xi_hat["theta"][state.j] - state.xi["theta"], tg.W["theta"][state.j]


class HandTask(Task):
    """r_x = ξ̇^x − c2 with ξ̇^x = J u (eq. 6), c2 = ξ̂^x_j − ξ^x_{j−1}, W = W^x_j."""

    name = "hand"

    def residual(self, state):
        tg = state.targets
        return state.hand_map, tg.xi_hat["x"][state.j] - state.xi["x"], tg.W["x"][state.j]


class HandObjectTask(Task):
    """r_y = A^z J u − c4 (eq. 7), c4 = ξ̂^y_j − ξ^y_{j−1} + A^y⁺ ȯ, W = W^y_j."""

    name = "hand_object"

    def residual(self, state):
        tg = state.targets
        c4 = tg.xi_hat["y"][state.j] - state.xi["y"] + tg.A["y"].T @ state.object_velocity
        return tg.Az @ state.hand_map, c4, tg.W["y"][state.j]


class DampingTask(Task):
    """w ‖N θ̇ − (I − A^θA^θᵀ)(θ̄ − θ_{j−1})‖², N = (I − A^θA^θᵀ) S: the directions the
    demonstrations never used, held at the demonstrations' mean posture θ̄ (the PCA mean of θ).

    A posture on the demonstrated subspace (θ − θ̄ in the span of A^θ) stays on it: the task then
    damps the motion out of it. A posture off it (a far start, a limit or an obstacle that pushed
    it out) is pulled back, as the joint task of eq. 13 pulls the demonstrated directions to ξ̂^θ.
    Zero in the latent space (there θ̇ = A^θ u has no such component).

    Parameters
    ----------
    weight : float ≥ 0, rad⁻²
    """

    name = "damping"

    def __init__(self, weight: float = 1e4):
        if not weight >= 0:
            raise ValueError(f"damping weight must be ≥ 0, got {weight}")
        self.weight = float(weight)

    def residual(self, state):
        M = state.space.null_projector
        if state.targets is None:  # a step built by hand, without a skill: no mean posture to hold
            return M, np.zeros(M.shape[0]), self.weight * np.eye(M.shape[0])
        offset = state.targets.mean["theta"] - state.theta
        c = state.space.homing * (offset - state.space.A_theta @ (state.space.A_theta.T @ offset))
        return M, c, self.weight * np.eye(M.shape[0])


def imitation_tasks():
    """The three tasks of eq. 13: joint angles, hand paths, hand–object vectors."""
    return [JointTask(), HandTask(), HandObjectTask()]


def controller_tasks(space):
    """The tasks the controller uses in a :class:`~pbdqp.qp.space.DecisionSpace`: eq. 13, plus the
    damping (rad⁻²) of never-demonstrated directions when the space has one (joint space)."""
    tasks = imitation_tasks()
    if space.damping > 0:
        tasks.append(DampingTask(space.damping))
    return tasks


def replaced(tasks, space: str, damping: float) -> None:
    """Say (a UserWarning) what ``tasks=`` drops: in the joint space with a damping, the controller's
    own tasks are eq. 13's and DampingTask(damping); a ``tasks`` list without a DampingTask replaces
    it too. ``extra_tasks=`` adds to them instead."""
    if tasks is None or space != "joint" or damping <= 0 or any(isinstance(t, DampingTask) for t in tasks):
        return
    import warnings

    warnings.warn(f"tasks= replaces the controller's own tasks, eq. 13's and DampingTask({damping:g}) of the joint space: "
                  "the damping is dropped; pass extra_tasks= to add yours to them", UserWarning, stacklevel=3)

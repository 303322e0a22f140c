"""A velocity damping task: every joint's motion kept small (pink's DampingTask)."""

from __future__ import annotations

import numpy as np

from .base import WeightedTask


class VelocityDampingTask(WeightedTask):
    """e = 0, ∂e/∂θ = I: the cost cost² ‖Δθ‖² on the step's joint motion Δθ = S u, radians (pink's
    DampingTask; not :class:`~pbdqp.qp.tasks.learned.DampingTask`, which damps only the directions
    the demonstrations never used).

    Parameters
    ----------
    cost : float or (n_joints,), per radian of a step's motion
    """

    name = "velocity damping"

    def __init__(self, cost=1e-2):
        super().__init__(cost)

    def error_and_jacobian(self, state):
        n = state.theta.size
        return np.zeros(n), np.eye(n)

    def affine_error(self, robot):
        """e = 0 (A = 0, e0 = 0) with J = I."""
        n = robot.n_joints
        return np.eye(n), np.zeros((n, n)), np.zeros(n)

    def __repr__(self):
        return f"VelocityDampingTask(cost={self.cost})"

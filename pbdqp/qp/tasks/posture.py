"""A posture task: the joints at a target posture (pink's PostureTask)."""

from __future__ import annotations

import numpy as np

from ...util.checks import finite_array
from .base import WeightedTask


_IDENTITIES: dict = {}


def identity(n: int) -> np.ndarray:
    """I (n, n), read-only (made once per size)."""
    if n not in _IDENTITIES:
        eye = np.eye(n)
        eye.setflags(write=False)
        _IDENTITIES[n] = eye
    return _IDENTITIES[n]


class PostureTask(WeightedTask):
    """e = θ − θ*, ∂e/∂θ = I: the joints drawn to the posture θ* (commonly a small cost beside a
    frame task, to settle the redundant directions).

    Parameters
    ----------
    cost : float, (n_joints,) or (n_joints, n_joints), per radian
    gain, lm_damping : :class:`~pbdqp.qp.tasks.base.WeightedTask`
    target : (n_joints,) θ*, radians, or None: set it with :meth:`set_target` before a step
    """

    name = "posture"

    def __init__(self, cost=1e-3, gain: float = 1.0, lm_damping: float = 0.0, target=None):
        super().__init__(cost, gain, lm_damping)
        self.target = None if target is None else finite_array("target", target, ndim=1)

    def set_target(self, theta) -> None:
        """θ* (n_joints,), radians (a copy)."""
        self.target = finite_array("target", theta, ndim=1)

    def checked_target(self, n_joints: int) -> np.ndarray:
        """θ* (n_joints,), refused when not set or of another size."""
        if self.target is None:
            raise ValueError("PostureTask has no target: call set_target() first")
        if self.target.shape != (n_joints,):
            raise ValueError(f"PostureTask: the target has {self.target.size} joints; the robot has {n_joints}")
        return self.target

    def error_and_jacobian(self, state):
        target = self.checked_target(state.theta.size)
        return state.theta - target, identity(state.theta.size)

    def affine_error(self, robot):
        """e = I θ − θ*."""
        eye = np.eye(robot.n_joints)
        return eye, eye, self.checked_target(robot.n_joints).copy()

    def __repr__(self):
        return f"PostureTask(cost={self.cost}, gain={self.gain:g}, lm_damping={self.lm_damping:g})"

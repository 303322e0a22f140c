"""A joint coupling task: joints that move together in fixed ratios (pink's JointCouplingTask)."""

from __future__ import annotations

import numpy as np

from ...util.checks import finite_array
from .base import WeightedTask


class JointCouplingTask(WeightedTask):
    """e = Σ_i r_i (θ_i − θ⁰_i) − b over the named joints: their combination held at b (e.g. two
    joints at equal angles: ratios (1, −1), b = 0); ∂e/∂θ the row of ratios (pink's
    JointCouplingTask, its reference the zero posture).

    Parameters
    ----------
    joints : sequence of str, joints of θ (``robot.joint_names``)
    ratios : sequence of float, one per joint
    cost : float, per radian of the combination
    b : float, radians (default 0)
    reference : (n_joints,) θ⁰, radians (default the zero posture)
    gain, lm_damping : :class:`~pbdqp.qp.tasks.base.WeightedTask`
    """

    def __init__(self, joints, ratios, cost=1.0, b: float = 0.0, reference=None, gain: float = 1.0, lm_damping: float = 0.0):
        joints = [joints] if isinstance(joints, str) else list(joints)
        self.ratios = finite_array("ratios", ratios, ndim=1)
        if len(joints) != self.ratios.size or not joints:
            raise ValueError(f"JointCouplingTask: one ratio per joint, got {len(joints)} joints and {self.ratios.size} ratios")
        super().__init__(cost, gain, lm_damping)
        self.joints, self.b = joints, float(b)
        self.reference = None if reference is None else finite_array("reference", reference, ndim=1)
        self.name = "coupling " + "+".join(joints)
        self._rows = {}

    def row(self, robot) -> np.ndarray:
        """(1, n_joints) the ratios at the joints' places in θ (made once per robot's joint order)."""
        key = tuple(robot.joint_names)
        if key not in self._rows:
            unknown = [j for j in self.joints if j not in robot.joint_names]
            if unknown:
                raise ValueError(f"JointCouplingTask: {unknown} are not joints of θ ({', '.join(robot.joint_names)})")
            A = np.zeros((1, robot.n_joints))
            for name, ratio in zip(self.joints, self.ratios):
                A[0, robot.joint_names.index(name)] += ratio
            self._rows[key] = A
        return self._rows[key]

    def error_and_jacobian(self, state):
        A = self.row(state.robot)
        offset = state.theta if self.reference is None else state.theta - self.reference
        return A @ offset - self.b, A

    def affine_error(self, robot):
        """e = A θ − (A θ⁰ + b)."""
        A = self.row(robot)
        e0 = np.array([self.b]) if self.reference is None else A @ self.reference + self.b
        return A, A, e0

    def __repr__(self):
        return f"JointCouplingTask({self.joints}, ratios={self.ratios.tolist()}, cost={self.cost}, b={self.b:g})"

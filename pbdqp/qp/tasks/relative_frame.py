"""A relative frame task: one frame's pose in another's (hand to hand; pink's RelativeFrameTask)."""

from __future__ import annotations

import numpy as np

from .base import WeightedTask
from .frame import pose_error, se3_target


class RelativeFrameTask(WeightedTask):
    """Bring frame ``frame``'s pose in frame ``root`` (T_r⁻¹ T_f) to a target: e = log₆(T_t⁻¹ T_r⁻¹ T_f),
    ∂e/∂θ = Jlog₆ (J_f − Ad(T_f⁻¹ T_r) J_r), both Jacobians in their frames' own axes (pink's
    RelativeFrameTask, its error and Jacobian).

    Parameters
    ----------
    frame, root : str, frames of the URDF
    position_cost : float or (3,), per metre; orientation_cost : float or (3,), per radian
    gain, lm_damping : :class:`~pbdqp.qp.tasks.base.WeightedTask`
    target : the target pose of ``frame`` in ``root`` (:func:`~pbdqp.qp.tasks.frame.se3_target`), or None
    """

    def __init__(self, frame: str, root: str, position_cost=1.0, orientation_cost=1.0, gain: float = 1.0,
                 lm_damping: float = 0.0, target=None):
        cost = np.concatenate([np.broadcast_to(np.asarray(position_cost, float), (3,)),
                               np.broadcast_to(np.asarray(orientation_cost, float), (3,))])
        super().__init__(cost, gain, lm_damping)
        self.frame, self.root = frame, root
        self.name = f"frame {frame} in {root}"
        self.target = None if target is None else se3_target(target, self.name)

    read_every_step = ("target",)

    def set_target(self, target) -> None:
        """The pose of ``frame`` in ``root`` to bring it to (root ← target), metres."""
        self.target = se3_target(target, self.name)

    def set_target_from(self, robot, theta) -> None:
        """The relative pose at posture θ (n_joints,) as the target."""
        f, r = robot.frame_kinematics(np.asarray(theta, float), [robot.frame_id(self.frame), robot.frame_id(self.root)],
                                      jacobian=False)[0]
        self.target = r.actInv(f)

    def error_and_jacobian(self, state):
        if self.target is None:
            raise ValueError(f"{type(self).__name__}({self.frame!r}, {self.root!r}) has no target: call set_target() first")
        T_f, J_f = state.frame(self.frame)
        T_r, J_r = state.frame(self.root)
        in_root = T_r.actInv(T_f)
        return pose_error(self.target.actInv(in_root), J_f - in_root.toActionMatrixInverse() @ J_r)

    def __repr__(self):
        return (f"RelativeFrameTask({self.frame!r}, {self.root!r}, cost={self.cost.tolist()}, gain={self.gain:g}, "
                f"lm_damping={self.lm_damping:g})")

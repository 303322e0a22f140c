"""A frame task: any URDF frame's position and/or orientation at a target pose (pink's FrameTask)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .base import WeightedTask


def se3_target(target, name: str) -> pin.SE3:
    """A target pose as a pinocchio.SE3 (a copy): an SE3, a (4, 4) homogeneous matrix, a
    (rotation (3, 3), position (3,)) pair, or a position (3,) alone (the rotation the identity)."""
    if isinstance(target, pin.SE3):
        return target.copy()
    if isinstance(target, tuple) and len(target) == 2:
        R, p = (np.asarray(v, float) for v in target)
    else:
        T = np.asarray(target, float)
        if T.shape == (3,):
            R, p = np.eye(3), T
        elif T.shape == (4, 4):
            R, p = T[:3, :3], T[:3, 3]
        else:
            raise ValueError(f"{name}: a target pose is a pinocchio.SE3, a (4, 4) matrix, a (rotation, position) pair "
                             f"or a position (3,); got an array of shape {T.shape}")
    if R.shape != (3, 3) or p.shape != (3,) or not (np.isfinite(R).all() and np.isfinite(p).all()):
        raise ValueError(f"{name}: a target pose needs a finite rotation (3, 3) and position (3,), got {R.shape} and {p.shape}")
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: the target's rotation is not a rotation matrix (RᵀR ≠ I or det < 0)")
    return pin.SE3(R, p)


def pose_error(E: pin.SE3, J_local: np.ndarray):
    """(e (6,), ∂e/∂θ (6, n)) of e = log₆(E), E = T_targetⁱⁿᵛ T (the frame's pose seen from its
    target): e = 0 at the target; ∂e/∂θ = Jlog₆(E) J_local, J_local the frame's Jacobian in its own
    axes (pinocchio's log6 and Jlog6; the linear coordinates first)."""
    return pin.log6(E).vector, pin.Jlog6(E) @ J_local


class FrameTask(WeightedTask):
    """Bring URDF frame ``frame`` to a target pose: e = log₆(T_t⁻¹ T(θ)), the frame's pose seen from
    the target, linear coordinates first, in the frame's own axes (pink's FrameTask: its error is
    −e and its Jacobian −∂e/∂θ, one cost).

    A target given as a position alone (3,) is a position task: e = p(θ) − p_t in world axes, its
    Jacobian the frame's linear rows in world axes, weighted by ``position_cost`` (log₆'s linear part
    depends on the rotation error too: a pose target with ``orientation_cost=0`` is pink's, and pulls
    the frame along a screw motion).

    Parameters
    ----------
    frame : str, a frame of the URDF (a link, a joint's frame)
    position_cost : float or (3,), per metre of position error (0: position free)
    orientation_cost : float or (3,), per radian of orientation error (0: orientation free)
    gain, lm_damping : :class:`~pbdqp.qp.tasks.base.WeightedTask`
    target : the target pose (:func:`se3_target`), or None: set it with :meth:`set_target` before a step
    """

    def __init__(self, frame: str, position_cost=1.0, orientation_cost=1.0, gain: float = 1.0, lm_damping: float = 0.0,
                 target=None):
        cost = np.concatenate([np.broadcast_to(np.asarray(position_cost, float), (3,)),
                               np.broadcast_to(np.asarray(orientation_cost, float), (3,))])
        super().__init__(cost, gain, lm_damping)
        self.frame = frame
        self.name = f"frame {frame}"
        self.target, self.position_only = None, False
        if target is not None:
            self.set_target(target)

    read_every_step = ("target",)

    def set_target(self, target) -> None:
        """The pose the frame is brought to (:func:`se3_target`), world ← target, metres; a position
        (3,) alone makes it a position task (class docstring)."""
        position = not isinstance(target, (pin.SE3, tuple)) and np.shape(target) == (3,)
        self.target = se3_target(target, self.name)
        if position != self.position_only:  # a change of kind counts in the version
            self.position_only = position

    def set_target_from(self, robot, theta) -> None:
        """The frame's own pose at posture θ (n_joints,) as the target."""
        placements, _ = robot.frame_kinematics(np.asarray(theta, float), [robot.frame_id(self.frame)], jacobian=False)
        self.target = placements[0]
        if self.position_only:
            self.position_only = False

    def cost_of(self, size: int):
        return self.cost[:3] if size == 3 else self.cost

    def error_and_jacobian(self, state):
        if self.target is None:
            raise ValueError(f"{type(self).__name__}({self.frame!r}) has no target: call set_target() first")
        T, J = state.frame(self.frame)
        if self.position_only:
            return T.translation - self.target.translation, T.rotation @ J[:3]
        return pose_error(self.target.actInv(T), J)

    def __repr__(self):
        return f"FrameTask({self.frame!r}, cost={self.cost.tolist()}, gain={self.gain:g}, lm_damping={self.lm_damping:g})"

"""Tasks: each gives (M, c, W) for the current state, with cost (M u − c)ᵀ W (M u − c).

The learned ones (:mod:`.learned`: the three tasks of eq. 13 and the damping of undemonstrated
directions) and the field's kinds, one per file as pink has them, each an error, its Jacobian, a
cost and a gain (:mod:`.base`): :class:`FrameTask`, :class:`RelativeFrameTask`,
:class:`PostureTask`, :class:`VelocityDampingTask`, :class:`JointCouplingTask`. A task of one's
own is a class with a ``name`` and a ``residual(state)`` returning (M (m, n_u), c (m,), W (m, m)),
or a :class:`WeightedTask` with ``error_and_jacobian(state)``.
"""

from .base import Task, WeightedTask, cost_factor
from .frame import FrameTask, pose_error, se3_target
from .joint_coupling import JointCouplingTask
from .learned import DampingTask, HandObjectTask, HandTask, JointTask, controller_tasks, imitation_tasks, replaced
from .posture import PostureTask
from .relative_frame import RelativeFrameTask
from .velocity_damping import VelocityDampingTask

__all__ = ["Task", "WeightedTask", "cost_factor", "FrameTask", "RelativeFrameTask", "PostureTask", "VelocityDampingTask",
           "JointCouplingTask", "pose_error", "se3_target", "DampingTask", "HandObjectTask", "HandTask", "JointTask",
           "controller_tasks", "imitation_tasks", "replaced"]

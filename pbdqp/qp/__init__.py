"""One controller step (paper VI-C) as a generic task-QP framework.

A task gives (M, c, W) for the current state (:mod:`.tasks`), a constraint gives (G, h) and/or
(A, b) (:mod:`.constraints`); a :class:`StepProblem` stacks them into one QP in the step unknown u of
a :class:`DecisionSpace` (:mod:`.space`), which any backend solves (:mod:`.solvers`: ``"analytic"``,
the paper's Lagrange closed form :func:`lagrange_step`; ``"proxsuite"``, a warm-started dense QP
kept across steps; or any of ``qpsolvers.available_solvers``). The step's normal equations are
written once in :mod:`.lagrange`.

Without a learned skill, :func:`task_step` makes one step from any posture with the field's task
kinds (:class:`FrameTask`, :class:`RelativeFrameTask`, :class:`PostureTask`,
:class:`VelocityDampingTask`, :class:`JointCouplingTask`: pink's conventions) or one's own.
"""

from ..errors import InfeasibleStepError, NotPositiveDefiniteError, SolverError
from .constraints import (AccelerationLimits, Constraint, HalfSpace, JointLimits, LinearInequality, VelocityLimits,
                          robot_limits)
from .collisions import Collisions
from .lagrange import StepWeights, cholesky_solve, lagrange_step, normal_equations
from .problem import StepProblem, stack_constraints
from .slack import with_slack
from .solvers import DEFAULT_SETTINGS, Solver, StepSolution, available_solvers, solve
from .space import SPACES, DecisionSpace
from .state import StepState
from .task_qp import TaskQP
from .task_step import TaskStep, task_problem, task_state, task_step
from .tasks import (DampingTask, FrameTask, HandObjectTask, HandTask, JointCouplingTask, JointTask, PostureTask,
                    RelativeFrameTask, Task, VelocityDampingTask, WeightedTask, controller_tasks, imitation_tasks)

__all__ = [
    "AccelerationLimits", "Collisions", "Constraint", "HalfSpace", "JointLimits", "LinearInequality", "VelocityLimits", "robot_limits",
    "lagrange_step",
    "normal_equations", "cholesky_solve", "StepWeights", "StepProblem", "stack_constraints", "with_slack",
    "DEFAULT_SETTINGS", "InfeasibleStepError", "NotPositiveDefiniteError", "Solver", "SolverError", "StepSolution",
    "available_solvers", "solve", "SPACES", "DecisionSpace", "StepState", "DampingTask", "HandObjectTask",
    "HandTask", "JointTask", "Task", "imitation_tasks", "controller_tasks",
    "FrameTask", "RelativeFrameTask", "PostureTask", "VelocityDampingTask", "JointCouplingTask", "WeightedTask",
    "TaskQP", "TaskStep", "task_problem", "task_state", "task_step",
]

"""How to imitate (paper VI-C) as a generic task-QP framework.

A task gives (M, c, W) for the current state, a constraint gives (G, h) and/or (A, b); a
:class:`StepProblem` stacks them into one QP in the step unknown u, which any backend solves:
``"analytic"`` (the paper's Lagrange closed form, :func:`lagrange_step`), ``"proxsuite"`` (warm-started
dense QP kept across steps) or any of ``qpsolvers.available_solvers``.
"""

from .constraints import Constraint, HalfSpace, JointLimits, LinearInequality, VelocityLimits
from .lagrange import lagrange_step
from .problem import StepProblem
from .solvers import (DEFAULT_SETTINGS, InfeasibleStepError, Solver, SolverError, StepSolution,
                      available_solvers, solve)
from .state import StepState
from .tasks import DampingTask, HandObjectTask, HandTask, JointTask, Task, controller_tasks, imitation_tasks

__all__ = [
    "Constraint", "HalfSpace", "JointLimits", "LinearInequality", "VelocityLimits", "lagrange_step",
    "StepProblem", "DEFAULT_SETTINGS", "InfeasibleStepError", "Solver", "SolverError", "StepSolution",
    "available_solvers", "solve", "StepState", "DampingTask", "HandObjectTask", "HandTask", "JointTask",
    "Task", "imitation_tasks", "controller_tasks",
]

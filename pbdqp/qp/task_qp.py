"""A task QP kept across steps: the robot, tasks, constraints and dt given once, one call per tick.

:class:`TaskQP` is :func:`pbdqp.qp.task_step` for a control loop. Where every task is a frame task
(:class:`~pbdqp.qp.tasks.FrameTask`) or of constant form (a posture task, a joint coupling, a
velocity damping: :meth:`pbdqp.qp.Task.constant_form`) and every constraint is a
:class:`~pbdqp.qp.JointLimits` or :class:`~pbdqp.qp.VelocityLimits`, with the solver "auto" or
"active_set" and numba installed, a step runs compiled (:mod:`pbdqp.qp.compiled_step`: the same
QP, tested equal); otherwise it is :func:`task_step` with one :class:`~pbdqp.qp.Solver` kept.
Targets are read at every step (``set_target`` between ticks takes effect at the next).
"""

from __future__ import annotations

import numpy as np

from ..errors import InfeasibleStepError, NotPositiveDefiniteError
from ..kinematics import compiled
from ..util.checks import instances
from ..util.on_read import OnRead
from .constraints import JointLimits, VelocityLimits
from .lagrange import constant_terms
from .solvers import Solver, StepSolution, active_constraints
from .solvers.active_set import NOT_PD, SOLVED, STATUS, TOL
from .task_step import DAMPING, TaskStep, checked_theta, joint_space, task_problem, task_state
from .tasks import FrameTask, VelocityDampingTask

#: the compiled dual active set's iteration limit (its backend's default; its tolerance: active_set.TOL)
MAX_ITER = 1000


class TaskQP:
    """A task QP from any posture, stepped once per tick.

    Parameters
    ----------
    robot : Robot
    tasks : list of Task
    dt : float, seconds per step
    constraints : list of Constraint
    solver : "auto" (compiled when the tasks and constraints allow, else daqp), or any backend name
    damping : float ≥ 0, pink's Tikhonov weight (:func:`task_step`)

    Attributes
    ----------
    engine : "numba" (the compiled step) or "python"
    """

    def __init__(self, robot, tasks, dt: float, constraints=(), solver: str = "auto", damping: float = DAMPING):
        self.robot, self.dt = robot, float(dt)
        self.tasks, self.constraints = instances("tasks", tasks), instances("constraints", constraints)
        if not self.tasks:
            raise ValueError("a task QP needs at least one task")
        if not self.dt > 0 or not np.isfinite(self.dt):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}")
        self.damping = float(damping)
        if not self.damping >= 0:
            raise ValueError(f"damping must be ≥ 0, got {damping}")
        self.frames = [t for t in self.tasks if type(t) is FrameTask]
        self.constant = [t for t in self.tasks if type(t) is not FrameTask]
        if self.damping > 0:
            self.constant.append(VelocityDampingTask(np.sqrt(self.damping)))
        space = joint_space(robot.n_joints)
        compiles = (solver in ("auto", "active_set") and compiled.available()
                    and all(type(c) in (JointLimits, VelocityLimits) for c in self.constraints)
                    and (not self.constant or constant_terms(self.constant, robot, space) is not None))
        self.engine = "numba" if compiles else "python"
        self.solver = Solver("daqp" if solver == "auto" else solver) if not compiles else None
        if compiles:
            self._prepare(space)

    def _prepare(self, space) -> None:
        robot, n, k = self.robot, self.robot.n_joints, len(self.frames)
        from ..kinematics.frames import frame_work
        from .compiled_step import step_work

        tree = robot.frame_tree([robot.frame_id(f.frame) for f in self.frames])
        self._tree, self._frame_work, self._work = tree.arrays(), frame_work(tree, n), step_work(n)
        self._R_t, self._p_t, self._W = np.zeros((k, 3, 3)), np.zeros((k, 3)), np.zeros((k, 6, 6))
        self._gain, self._lm, self._position = np.zeros(k), np.zeros(k), np.zeros(k, dtype=np.bool_)
        lo, hi, vmax = np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf)
        for c in self.constraints:
            bounds = c.posture_bounds(robot)
            if bounds is not None:
                lo, hi = np.maximum(lo, bounds[0]), np.minimum(hi, bounds[1])
            speed = c.step_bounds(robot)
            if speed is not None:
                vmax = np.minimum(vmax, speed)
        self._bounds = (lo, hi, vmax)
        self._space, self._terms, self._signature = space, None, None

    def _constant(self):
        """(P0, k0, K0) of the constant tasks, made again when one of their targets, costs or gains changed."""
        signature = tuple((id(t), np.asarray(getattr(t, "target", None), float).tobytes(), np.asarray(getattr(t, "cost", 0.0), float).tobytes(),
                           getattr(t, "gain", 1.0), getattr(t, "b", 0.0)) for t in self.constant)
        if signature != self._signature:
            n = self.robot.n_joints
            terms = constant_terms(self.constant, self.robot, self._space) if self.constant else \
                (np.zeros((n, n)), np.zeros(n), np.zeros((n, n)))
            self._terms, self._signature = terms, signature
        return self._terms

    def step(self, theta, velocity=None) -> TaskStep:
        """One step from posture θ (n_joints,) radians: the :class:`TaskStep` (its ``problem``,
        ``state`` and the solution's ``active`` made when first read on the compiled engine)."""
        if self.engine == "python":
            problem, state = task_problem(self.robot, theta, self.tasks, self.dt, self.constraints, self.damping, velocity)
            solution = self.solver.solve(problem)
            delta = np.asarray(solution.u, float).copy()
            return TaskStep(state.theta + delta, delta, delta / self.dt, problem=problem, solution=solution, state=state)
        from .compiled_step import task_step_kernel

        theta = checked_theta(self.robot, theta)
        for f, task in enumerate(self.frames):
            if task.target is None:
                raise ValueError(f"FrameTask({task.frame!r}) has no target: call set_target() first")
            self._R_t[f] = task.target.rotation
            self._p_t[f] = task.target.translation
            size = 3 if task.position_only else 6
            self._W[f, :size, :size] = task.weight(size)
            self._gain[f], self._lm[f], self._position[f] = task.gain, task.lm_damping, task.position_only
        P0, k0, K0 = self._constant()
        lo, hi, vmax = self._bounds
        work = self._work
        status, iterations, rows = task_step_kernel(theta, *self._tree, *self._frame_work, self._R_t, self._p_t, self._W, self._gain,
                                                    self._lm, self._position, P0, k0, K0, lo, hi, vmax, self.dt, *work, TOL, MAX_ITER)
        if status != SOLVED:
            error = NotPositiveDefiniteError if status == NOT_PD else InfeasibleStepError
            raise error(f"the task step from this posture failed: {STATUS[status]}")
        delta = work[11].copy()
        problem = OnRead(problem_of, (self.robot, theta, self.tasks, self.dt, self.constraints, self.damping, velocity))
        step = TaskStep(theta + delta, delta, delta / self.dt, problem=problem, solution=None,
                        state=OnRead(task_state, (self.robot, theta, self.dt, velocity)))
        step.solution = OnRead(compiled_solution, (step, delta, int(iterations)))  # its active rows named from step.problem
        return step


def problem_of(*arguments):
    """The qpsolvers.Problem of :func:`task_problem` (without its state)."""
    return task_problem(*arguments)[0]


def compiled_solution(step: TaskStep, u: np.ndarray, iterations: int) -> StepSolution:
    """The compiled step's StepSolution, its active constraints named from the step's problem."""
    return StepSolution(u, "solved", True, iterations=iterations, solver="active_set",
                        active=active_constraints(step.problem, u))


"""A task QP kept across steps: the robot, tasks, constraints and dt given once, one call per tick.

:class:`TaskQP` is :func:`pbdqp.qp.task_step` for a control loop. Where every constraint is a
:class:`~pbdqp.qp.JointLimits` or :class:`~pbdqp.qp.VelocityLimits`, with the solver "auto" or
"active_set" and numba installed, a step runs compiled (:mod:`pbdqp.qp.compiled_step`: the same
QP, tested equal): the frame tasks (:class:`~pbdqp.qp.tasks.FrameTask`,
:class:`~pbdqp.qp.tasks.RelativeFrameTask`) and the tasks of constant form (a posture task, a joint
coupling, a velocity damping: :meth:`pbdqp.qp.Task.constant_form`) inside the kernel; a task of
one's own (its Python ``residual``) evaluated in Python at every step and its terms of the normal
equations handed to the kernel (``python_tasks``). Otherwise a step is :func:`task_step` with one
:class:`~pbdqp.qp.Solver` kept. Targets are read at every step (``set_target`` between ticks takes
effect at the next).
"""

from __future__ import annotations

import numpy as np

from ..errors import InfeasibleStepError, NotPositiveDefiniteError
from ..kinematics import compiled
from ..util.checks import instances
from ..util.on_read import OnRead
from . import compiled_step
from .constraints import JointLimits, VelocityLimits, outside_sentence
from .lagrange import constant_terms
from .solvers import Solver, StepSolution, active_constraints
from .solvers.active_set import NOT_PD, SOLVED, STATUS, TOL
from .problem import StepProblem
from .task_step import DAMPING, TaskStep, checked_theta, joint_space, task_problem, task_state, task_step
from .tasks import VelocityDampingTask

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
    solver : "auto" (compiled when the tasks and constraints allow, else daqp), any backend name, or
        a :class:`~pbdqp.qp.Solver` (the Python step with it)
    damping : float ≥ 0, pink's Tikhonov weight (:func:`task_step`)

    Attributes
    ----------
    engine : "numba" (the compiled step) or "python"
    python_tasks : list of the tasks whose residuals the compiled step evaluates in Python (one's own)
    """

    def __init__(self, robot, tasks, dt: float, constraints=(), solver: str = "auto", damping: float = DAMPING):
        self.robot, self.dt, self._shape = robot, float(dt), (robot.n_joints,)
        self.tasks, self.constraints = instances("tasks", tasks), instances("constraints", constraints)
        if not self.tasks:
            raise ValueError("a task QP needs at least one task")
        if not self.dt > 0 or not np.isfinite(self.dt):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}")
        self.damping = float(damping)
        if not self.damping >= 0:
            raise ValueError(f"damping must be ≥ 0, got {damping}")
        space = joint_space(robot.n_joints)
        self.frames, others = compiled_step.split_frames(self.tasks)
        self.constant, self.python_tasks = [], []
        for task in others:  # of constant form (in the kernel), or one's own (its residual in Python)
            (self.python_tasks if task.constant_form(robot, space) is None else self.constant).append(task)
        if self.damping > 0:
            self.constant.append(VelocityDampingTask(np.sqrt(self.damping)))
        compiles = (isinstance(solver, str) and solver in ("auto", "active_set") and compiled.available()
                    and all(type(c) in (JointLimits, VelocityLimits) for c in self.constraints))
        self.engine = "numba" if compiles else "python"
        self.solver = None if compiles else solver if isinstance(solver, Solver) else Solver("daqp" if solver == "auto" else solver)
        if compiles:
            self._prepare(space)

    def _prepare(self, space) -> None:
        robot, n, k = self.robot, self.robot.n_joints, len(self.frames)
        tree = robot.frame_tree(compiled_step.tree_frames(robot, self.frames))
        self._arrays = arrays = compiled_step.StepArrays(tree.arrays(), n, k)
        self._poses, self._W = compiled_step.spec_views(arrays.spec)  # views into the spec's rows
        self._versions = [-1] * k  # the task version each row holds
        lo, hi, vmax = np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf)
        for c in self.constraints:
            bounds = c.posture_bounds(robot)
            if bounds is not None:
                lo, hi = np.maximum(lo, bounds[0]), np.minimum(hi, bounds[1])
            speed = c.step_bounds(robot)
            if speed is not None:
                vmax = np.minimum(vmax, speed)
        arrays.terms[:, 2 * n + 1], arrays.terms[:, 2 * n + 2], arrays.terms[:, 2 * n + 3] = lo, hi, vmax
        arrays.add_outside(bool(self.python_tasks))
        self._space, self._signature = space, None
        # the library's tasks count their changes (WeightedTask.version); without a count: made every step
        self._counted = all(hasattr(t, "version") for t in self.constant)
        self._outside = StepProblem(self.python_tasks) if self.python_tasks else None

    def _pack(self) -> None:
        """The frame tasks' targets, weights, gains into the kernel's spec, and the constant tasks'
        terms (P0, K0, k0) into its terms when one of their targets, costs or gains changed."""
        compiled_step.pack_frames(self.frames, self._arrays.spec, self._poses, self._W, self._versions)
        if not self.constant:
            return
        signature = [t.version for t in self.constant] if self._counted else None
        if signature is None or signature != self._signature:
            n, terms = self.robot.n_joints, self._arrays.terms
            made = constant_terms(self.constant, self.robot, self._space)
            if made is None:
                raise ValueError("a task of this TaskQP no longer has a constant form (a Levenberg–Marquardt term set "
                                 "since?): make a new TaskQP for it")
            terms[:, :n], terms[:, 2 * n], terms[:, n:2 * n] = made
            self._signature = signature

    def solve(self, theta) -> np.ndarray:
        """The step's joint velocity Δθ / dt (n_joints,) rad/s from posture θ (pink's ``solve_ik``
        returns this); a new array."""
        if type(theta) is not np.ndarray or theta.dtype != np.float64 or theta.shape != self._shape:
            theta = checked_theta(self.robot, theta)  # as it is when a float array of the robot's joints (the kernel checks it is finite)
        return self._delta(theta) / self.dt

    def posture(self, theta) -> np.ndarray:
        """The next posture θ + Δθ (n_joints,) radians from posture θ: the command of a position-
        controlled robot; a new array."""
        if type(theta) is not np.ndarray or theta.dtype != np.float64 or theta.shape != self._shape:
            theta = checked_theta(self.robot, theta)
        return theta + self._delta(theta)

    def _delta(self, theta) -> np.ndarray:
        """The step Δθ from θ (a float array of the robot's joints): the compiled kernel's buffer (a view, valid until the
        next step), or the Python step's."""
        if self.engine == "python":
            return self.step(theta).delta
        self._pack()
        arrays = self._arrays
        if self._outside is not None:  # the tasks of one's own: their residuals here, their terms added in the kernel
            n = self.robot.n_joints
            P, q = self._outside.cost(task_state(self.robot, theta, self.dt))
            np.multiply(P, 0.5, out=arrays.outside[:, :n])  # P u = b of ½uᵀPu + qᵀu: ½P, −½q
            np.multiply(q, -0.5, out=arrays.outside[:, n])
        status, self.iterations = compiled_step.task_step_kernel(theta, arrays.data, arrays.ints, arrays.bools, self.dt, TOL,
                                                                 MAX_ITER)
        if status != SOLVED:
            if status == compiled_step.NOT_FINITE:
                checked_theta(self.robot, theta)  # names the value
            error = NotPositiveDefiniteError if status == NOT_PD else InfeasibleStepError
            outside = outside_sentence(self.robot, theta, self.constraints)
            raise error(f"the task step from this posture failed: {STATUS[status]} (constraints: "
                        f"{', '.join(c.name for c in self.constraints) or 'none'})" + (f": {outside}" if outside else ""))
        return arrays.u

    def step(self, theta, velocity=None) -> TaskStep:
        """One step from posture θ (n_joints,) radians: the :class:`TaskStep` (its ``problem``,
        ``state`` and the solution's ``active`` made when first read on the compiled engine)."""
        if self.engine == "python":
            return task_step(self.robot, theta, self.tasks, self.dt, self.solver, self.constraints, self.damping, velocity)
        theta = checked_theta(self.robot, theta)
        delta = self._delta(theta).copy()
        rate = delta / self.dt
        problem = OnRead(problem_of, (self.robot, theta, self.tasks, self.dt, self.constraints, self.damping, velocity))
        step = TaskStep(theta + delta, delta, rate, problem=problem, solution=None,
                        state=OnRead(task_state, (self.robot, theta, self.dt, velocity)))
        step.solution = OnRead(compiled_solution, (step, delta, int(self.iterations)))  # its active rows named from step.problem
        return step


def problem_of(*arguments):
    """The qpsolvers.Problem of :func:`task_problem` (without its state)."""
    return task_problem(*arguments)[0]


def compiled_solution(step: TaskStep, u: np.ndarray, iterations: int) -> StepSolution:
    """The compiled step's StepSolution, its active constraints named from the step's problem."""
    return StepSolution(u, "solved", True, iterations=iterations, solver="active_set",
                        active=active_constraints(step.problem, u))


"""One task-QP step from any posture, no skill needed: the robot, its posture, tasks, constraints,
dt and a solver in; the step, its QP and the solver's answer out.

The unknown is the step's joint motion u = Δθ = θ_j − θ_{j−1} (radians; the velocity is u / dt).
The QP is the step problem every controller of the project solves (:class:`pbdqp.qp.StepProblem`:
P = 2 Σ MᵀWM, q = −2 Σ MᵀWc over the tasks, the constraints' rows G u ≤ h, A u = b), here with
no learned target: the field's task kinds (:mod:`pbdqp.qp.tasks`), a task of one's own, and the
library's constraints (joint, velocity and acceleration limits, half-spaces, distances). With a
frame task and a posture task, joint and velocity limits, it is pink's ``solve_ik`` step (its cost,
gain, Levenberg–Marquardt and Tikhonov conventions; tested equal step for step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers

from ..errors import SolverError
from ..util.checks import finite_array, instances
from ..util.on_read import ComputedOnRead
from .constraints import outside_sentence
from .problem import StepProblem
from .solvers import Solver, StepSolution
from .space import DecisionSpace
from .state import StepState

#: the Tikhonov damping of :func:`task_step` (pink's default): damping · ‖Δθ‖² in pink's ½-scaled cost
DAMPING = 1e-12

_SPACES: dict = {}
_ZEROS: dict = {}


def zeros(n: int) -> np.ndarray:
    """(n,) zeros, read-only (made once per size): a state's rest velocity, lag and object motion."""
    if n not in _ZEROS:
        _ZEROS[n] = np.zeros(n)
        _ZEROS[n].setflags(write=False)
    return _ZEROS[n]


def joint_space(n_joints: int) -> DecisionSpace:
    """The decision space u = Δθ of ``n_joints`` joints (S = I, nothing learned; made once per size)."""
    if n_joints not in _SPACES:
        _SPACES[n_joints] = DecisionSpace("joint", np.zeros((n_joints, 0)))
    return _SPACES[n_joints]


@dataclass(eq=False)
class TaskStep:
    """One step of :func:`task_step` (or :meth:`pbdqp.qp.TaskQP.step`).

    Attributes
    ----------
    theta : (n_joints,) θ_j = θ_{j−1} + delta, radians
    delta : (n_joints,) the step's joint motion Δθ, radians
    velocity : (n_joints,) delta / dt, rad/s (pink's ``solve_ik`` returns this)
    problem : qpsolvers.Problem, the step's QP (its rows named in ``problem.constraint_rows``)
    solution : StepSolution, the solver's answer (status, iterations, active constraints, time)
    state : StepState, what the tasks and constraints were evaluated at
    (A compiled step builds ``problem``, ``state`` and the solution's ``active`` names when first read.)
    """

    theta: np.ndarray
    delta: np.ndarray
    velocity: np.ndarray
    problem: qpsolvers.Problem = ComputedOnRead()
    solution: StepSolution = ComputedOnRead()
    state: StepState = ComputedOnRead()


class TaskState(StepState):
    """The :class:`StepState` of a step without a skill: its hands' coordinates x and Jacobian J̃
    computed when first read (a frame task reads its frames instead; a half-space or a distance
    constraint reads the hands)."""

    @property
    def x(self) -> np.ndarray:
        """(3 n_hands,) the hands' positions at θ_{j−1}, metres (computed when first read)."""
        if self.__dict__.get("_x") is None:
            self.__dict__["_x"], self.__dict__["_J"] = self.robot.hands_and_jacobian_unchecked(self.theta)
        return self.__dict__["_x"]

    @x.setter
    def x(self, value):
        self.__dict__["_x"] = value

    @property
    def J_tilde(self) -> np.ndarray:
        """(3 n_hands, n_joints) the hands' Jacobian at θ_{j−1} (computed when first read)."""
        if self.__dict__.get("_J") is None:
            self.x
        return self.__dict__["_J"]

    @J_tilde.setter
    def J_tilde(self, value):
        self.__dict__["_J"] = value


def checked_theta(robot, theta) -> np.ndarray:
    """θ as a finite float array (n_joints,) (a copy), refused naming its shape otherwise."""
    theta = finite_array("theta", theta, ndim=1)
    if theta.shape != (robot.n_joints,):
        raise ValueError(f"theta must have {robot.n_joints} joint values ({', '.join(robot.joint_names)}), got {theta.shape}")
    return theta


def task_state(robot, theta, dt: float, velocity=None) -> StepState:
    """The :class:`StepState` of a step from posture θ (n_joints,) radians, without a skill: its hands'
    coordinates and Jacobian, the joint space u = Δθ, no targets; ``velocity`` (n_joints,) rad/s
    the last command's (for acceleration limits; default at rest)."""
    theta = checked_theta(robot, theta)
    dt = float(dt)
    if not dt > 0 or not np.isfinite(dt):
        raise ValueError(f"dt must be a positive number of seconds, got {dt}")
    if velocity is not None:
        velocity = finite_array("velocity", velocity, ndim=1)
        if velocity.shape != theta.shape:
            raise ValueError(f"velocity must have {robot.n_joints} values, got {velocity.shape}")
    n = robot.n_joints
    return TaskState(j=1, theta=theta, x=None, J_tilde=None, space=joint_space(n), xi={}, targets=None, robot=robot, dt=dt,
                     object_velocity=zeros(3 * robot.n_hands), velocity=zeros(n) if velocity is None else velocity,
                     lag=zeros(n))


def task_problem(robot, theta, tasks, dt: float, constraints=(), damping: float = DAMPING, velocity=None):
    """(qpsolvers.Problem, StepState) of one step from θ: min Σ tasks + damping ‖Δθ‖² (pink's scale)
    subject to the constraints (module docstring); the arguments as :func:`task_step`'s."""
    tasks = instances("tasks", tasks)
    constraints = instances("constraints", constraints)
    if not tasks:
        raise ValueError("a task step needs at least one task")
    damping = float(damping)
    if not damping >= 0:
        raise ValueError(f"damping must be ≥ 0, got {damping}")
    state = task_state(robot, theta, dt, velocity)
    return StepProblem(tasks, constraints, damping).qp(state), state


def solved(solver, problem, robot, theta, constraints) -> StepSolution:
    """``solver.solve(problem)``; a failure from a posture outside the constraints' joint bounds says
    which joint and by how much (:func:`pbdqp.qp.constraints.outside_sentence`)."""
    try:
        return solver.solve(problem)
    except SolverError as exc:
        sentence = outside_sentence(robot, theta, constraints)
        if sentence is None:
            raise
        raise SolverError(f"{exc}: {sentence}") from None


def task_step(robot, theta, tasks, dt: float, solver="daqp", constraints=(), damping: float = DAMPING,
              velocity=None, settings=None) -> TaskStep:
    """One task-QP step from posture θ: the motion Δθ that meets ``tasks`` at (weighted) best within
    ``constraints`` (module docstring).

    Parameters
    ----------
    robot : Robot
    theta : (n_joints,) θ_{j−1}, radians
    tasks : list of Task (:mod:`pbdqp.qp.tasks`: FrameTask, PostureTask, …, or one's own)
    dt : float, seconds per step
    solver : str (a backend of :func:`pbdqp.qp.available_solvers`) or a :class:`~pbdqp.qp.Solver`
        kept across steps (a warm start)
    constraints : list of Constraint (JointLimits, VelocityLimits, HalfSpace, Collisions, …)
    damping : float ≥ 0, pink's Tikhonov weight: ½ damping ‖Δθ‖² in its ½-scaled cost
    velocity : (n_joints,) rad/s, the last command's (acceleration limits), default at rest
    settings : the backend's settings, with a solver's name

    Returns
    -------
    TaskStep

    Raises
    ------
    pbdqp.SolverError
        The solver found no solution (an infeasible set of constraints among the causes).
    """
    problem, state = task_problem(robot, theta, tasks, dt, constraints, damping, velocity)
    solver = solver if isinstance(solver, Solver) else Solver(solver, settings=settings)
    solution = solved(solver, problem, robot, state.theta, constraints)
    delta = np.asarray(solution.u, float).copy()
    return TaskStep(theta=state.theta + delta, delta=delta, velocity=delta / state.dt, problem=problem,
                    solution=solution, state=state)

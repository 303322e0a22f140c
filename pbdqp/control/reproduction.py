"""Reproduction of a skill for a new object position (paper VI-C, VII): the greedy step controller."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import qpsolvers

from ..errors import InfeasibleStepError, NotPositiveDefiniteError, SolverError
from ..qp.lagrange import cholesky_solve, step_weights
from ..qp.problem import StepProblem
from ..qp.slack import with_slack
from ..qp.solvers import Solver
from ..qp.space import decision_space
from ..qp.state import StepState
from ..qp.tasks import controller_tasks
from ..util.checks import finite_array
from . import kernels
from .metric import MAX_PRECISION, imitation_cost, targets


@dataclass(eq=False)
class Motion:
    """Fields shared by one reproduction and a batch of them (a batch adds a leading axis)."""

    t: np.ndarray
    theta: np.ndarray
    x: np.ndarray
    y: np.ndarray
    h: np.ndarray
    h_proba: np.ndarray
    H: np.ndarray


@dataclass(eq=False)
class Reproduction(Motion):
    """A reproduced motion.

    Attributes
    ----------
    t : (T,) seconds
    theta : (T, n_joints) radians; x : (T, 3 n_hands) metres; y : (T, 3 n_hands) metres (x − o)
    h : (T, n_hands) hand commands in {0, 1} (P(h = 1 | t) > 0.5 from the BMM); h_proba : (T, n_hands)
    H : (T,) imitation metric at every step (eq. 12)
    object_position : (3 n_hands,) metres
    stats : dict of per-step solver statistics, arrays of length T − 1: "iterations", "solve_time" (s),
        "n_active" and lists "status", "active"
    """

    object_position: np.ndarray
    solver: str
    space: str
    stats: dict = field(default_factory=dict)

    @property
    def H_mean(self) -> float:
        """The mean of H over the T steps."""
        return float(np.mean(self.H))


def object_vector(object_position, n_hands: int) -> np.ndarray:
    """o of eq. 1 as (3 n_hands,): a (3,) point is used for every hand, a (3 n_hands,) is taken as is."""
    o = finite_array("object_position", object_position, ndim=1)
    if o.shape == (3,):
        return np.tile(o, n_hands)
    if o.shape != (3 * n_hands,):
        raise ValueError(f"object_position must have 3 values (one point for every hand) or {3 * n_hands} (one per hand), got {o.shape}")
    return o


def start_posture(skill, robot, theta0, space, constraints=()):
    """θ at t_0: the generalised θ̂_0 by default (clipped into any JointLimits among ``constraints``,
    since the generalised posture may sit just outside a limit the demonstrations touched); a given
    θ0 is used as is, and in the latent space it is projected on the latent subspace."""
    tg = targets(skill)
    A, mean = tg.A["theta"], tg.mean["theta"]
    if theta0 is None:
        theta = A @ tg.xi_hat["theta"][0] + mean
        for c in constraints:
            box = c.posture_bounds(robot)
            if box is not None:
                theta = np.clip(theta, *box)
        return theta
    theta0 = finite_array("theta0", theta0, ndim=1)
    if theta0.shape != (robot.n_joints,):
        raise ValueError(f"theta0 must have {robot.n_joints} values, got {theta0.shape}")
    if space == "latent":
        return A @ (A.T @ (theta0 - mean)) + mean
    return theta0


def resolve_solver(solver: str, constraints) -> str:
    """The backend a controller uses: ``"auto"`` is the paper's ``"analytic"`` step without
    constraints and the dual active-set QP (``"active_set"``, compiled) with them; any other name
    is taken as it is. A constrained analytic step is refused."""
    if solver == "auto":
        return "active_set" if constraints and kernels.available() else ("daqp" if constraints else "analytic")
    if solver == "analytic" and constraints:
        raise ValueError("the analytic solver handles no constraints; choose a QP solver ('active_set', 'daqp', ...) or 'auto'")
    return solver


def reproduce(skill, robot, object_position, solver: str = "auto", space: str = "latent", constraints=(),
              theta0=None, tasks=None, damping: float = 1e4, object_velocity=None, fallback: str | None = None,
              max_precision: float = MAX_PRECISION, engine: str = "auto", slack: float | None = None,
              settings=None) -> Reproduction:
    """Reproduce a skill for an object position with the greedy optimal controller of VI-C.

    At every step j the unknown u minimises the step cost of eq. 13 (tasks from
    :func:`pbdqp.qp.imitation_tasks`) subject to ``constraints``; θ_j = θ_{j−1} + S u.

    Parameters
    ----------
    skill : Skill
    robot : Robot
    object_position : (3,) one point for every hand (eq. 1), or (3 n_hands,) one per hand, metres
    solver : "auto" (default: "analytic" without constraints, "active_set" with them), "analytic"
        (no constraints), "active_set" (the compiled dual active-set QP), "proxsuite", or a name in
        ``qpsolvers.available_solvers``
    space : "latent" (the paper: u = ξ̇^θ) or "joint" (u = θ̇ in all joints, plus a damping of the
        directions never demonstrated, weight ``damping`` in rad⁻², see DampingTask)
    constraints : sequence of :mod:`pbdqp.qp` constraints
    theta0 : (n_joints,) start posture (default: the generalised θ̂ at t_0, clipped into JointLimits)
    tasks : list of tasks replacing the three of eq. 13
    object_velocity : (3 n_hands,) ȯ in metres per step (default 0, as in the paper)
    fallback : backend tried when ``solver`` fails at a step (reported in ``stats["status"]``)
    settings : mapping of backend settings for ``solver`` (see :class:`pbdqp.qp.Solver`; an unknown
        name is a TypeError)
    slack : None (default: an infeasible step raises InfeasibleStepError), or a weight w > 0 for
        the slack mode: every inequality row may be violated by s ≥ 0 at an exact penalty (see
        :func:`pbdqp.qp.slack.with_slack`; w = 10 is plenty for the tasks here), and the largest violation of each
        step is reported in ``stats["violation"]`` (in the rows' units)
    engine : "auto" runs the whole rollout in the compiled kernel of :mod:`pbdqp.control.kernels`
        (when numba imports) for the "analytic" and "active_set" solvers with the tasks of eq. 13,
        ȯ = 0, no slack and no fallback, and constraints that compile (JointLimits, VelocityLimits,
        HalfSpace, LinearInequality: :func:`pbdqp.control.kernels.constraint_arrays`); "python" steps
        in Python with pinocchio's kinematics (the path every other case takes). The compiled path
        reports the number of active rows per step in ``stats["n_active"]``, not their names.

    Returns
    -------
    Reproduction

    Raises
    ------
    InfeasibleStepError
        A step's constraint set is infeasible or the solver failed; the message names the step and
        the constraints.
    """
    skill.check_robot(robot)
    constraints = list(constraints)
    if engine not in ("auto", "python"):
        raise ValueError(f"engine must be 'auto' or 'python', got {engine!r}")
    solver = resolve_solver(solver, constraints)
    tg = targets(skill, max_precision)
    decision = decision_space(tg, space, damping)
    o = object_vector(object_position, robot.n_hands)
    for sentence in robot.unreachable(o):
        warnings.warn(f"unreachable object: {sentence}; the reproduction will not get there", UserWarning, stacklevel=2)
    odot = np.zeros_like(o) if object_velocity is None else object_vector(object_velocity, robot.n_hands)
    A_th, m_th = tg.A["theta"], tg.mean["theta"]
    S = decision.S
    fast = tasks is None  # the tasks of eq. 13: the hoisted normal equations of StepWeights
    weights = step_weights(tg, decision) if fast else None
    T = skill.T
    proba = skill.hands()
    compiled_rows = None
    if fast and solver in ("analytic", "active_set") and engine == "auto" and not np.any(odot) and slack is None \
            and fallback is None and not settings and kernels.available():
        compiled_rows = kernels.constraint_arrays(constraints, robot, decision.n_u, np.diff(skill.t))
    if compiled_rows is not None:
        names = ", ".join(c.name for c in constraints) or "no constraints"
        try:
            theta, X, H, n_active, iters = (a[0] for a in kernels.rollout_contexts(
                tg, weights, robot.tree, start_posture(skill, robot, theta0, space, constraints), o[None],
                constraints=compiled_rows))
        except (NotPositiveDefiniteError, InfeasibleStepError) as exc:
            raise InfeasibleStepError(f"{str(exc).removeprefix('context 0, ')}; constraints: {names}") from None
        stats = {"iterations": iters, "solve_time": np.zeros(T - 1), "n_active": n_active,
                 "status": ["solved"] * (T - 1), "active": [[] for _ in range(T - 1)], "engine": "numba"}
        return Reproduction(skill.t.copy(), theta, X, X - o, skill.hand_commands(), proba, H, o, solver, space, stats)
    runner = Solver(solver, fallback=fallback, settings=settings)
    problem = StepProblem(controller_tasks(decision) if tasks is None else list(tasks), constraints)
    theta = np.empty((T, robot.n_joints))
    X = np.empty((T, 3 * robot.n_hands))
    theta[0] = start_posture(skill, robot, theta0, space, constraints)
    iters, times, n_active, status, active = (np.zeros(T - 1, int), np.zeros(T - 1), np.zeros(T - 1, int), [], [])
    violation = np.zeros(T - 1)
    A_x, m_x, A_y, m_y = tg.A["x"], tg.mean["x"], tg.A["y"], tg.mean["y"]
    xi_hat_th, xi_hat_x, xi_hat_y = tg.xi_hat["theta"], tg.xi_hat["x"], tg.xi_hat["y"]
    for j in range(1, T):
        th = theta[j - 1]
        x, J_tilde = robot.hands_and_jacobian_unchecked(th)
        X[j - 1] = x
        xi = {"theta": (th - m_th) @ A_th, "x": (x - m_x) @ A_x, "y": (x - o - m_y) @ A_y}
        if fast:
            c4 = xi_hat_y[j] - xi["y"] + odot @ A_y
            P, b = weights.normal_equations(j, weights.hand_map(J_tilde), xi_hat_th[j] - xi["theta"],
                                            xi_hat_x[j] - xi["x"], c4)
            if solver == "analytic":
                try:
                    u = cholesky_solve(P, b)
                except NotPositiveDefiniteError as exc:
                    raise InfeasibleStepError(f"step {j} of {T - 1}: {exc}") from None
                theta[j] = th + S @ u
                iters[j - 1] = 1
                status.append("solved")
                active.append([])
                continue
            G = h = Aeq = beq = None
            rows = eq_rows = []
            if constraints:
                state = StepState(j, th, x, J_tilde, decision, xi, tg, robot, float(skill.t[j] - skill.t[j - 1]), odot)
                G, h, rows = problem.inequalities(state)
                Aeq, beq, eq_rows = problem.equalities(state)
            qp = qpsolvers.Problem(2.0 * P, -2.0 * b, G, h, Aeq, beq)
            qp.constraint_rows, qp.equality_rows = rows, eq_rows
        else:
            state = StepState(j, th, x, J_tilde, decision, xi, tg, robot, float(skill.t[j] - skill.t[j - 1]), odot)
            qp = problem.qp(state)
        if slack is not None and qp.G is not None:
            qp = with_slack(qp, slack)
        try:
            sol = runner.solve(qp)
        except SolverError as exc:
            names = ", ".join(c.name for c in constraints) or "no constraints"
            raise InfeasibleStepError(f"step {j} of {T - 1}: {exc}; constraints: {names}") from None
        if slack is not None and qp.G is not None:
            n_u = S.shape[1]
            violation[j - 1] = float(np.max(sol.u[n_u:], initial=0.0))
            sol.u = sol.u[:n_u]
        theta[j] = th + S @ sol.u
        iters[j - 1], times[j - 1], n_active[j - 1] = sol.iterations, sol.solve_time, len(sol.active)
        status.append(sol.status)
        active.append(sol.active)
    X[T - 1] = robot.hands(theta[T - 1])

    Y = X - o
    H, _ = imitation_cost(skill, theta, X, Y, max_precision)
    stats = {"iterations": iters, "solve_time": times, "n_active": n_active, "status": status, "active": active}
    if slack is not None:
        stats["violation"] = violation
    return Reproduction(skill.t.copy(), theta, X, Y, skill.hand_commands(), proba, H, o, solver, space, stats)

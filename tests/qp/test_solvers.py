"""The controller (paper VI-C): analytic Lagrange solution vs every QP backend, constraints, KKT."""

import numpy as np
import pytest
import qpsolvers

from pbdqp import imitation_cost, learn, reproduce
from pbdqp.qp import SolverError
from pbdqp.qp import (HalfSpace, InfeasibleStepError, JointLimits, LinearInequality, Solver, StepProblem,
                      Task, VelocityLimits, available_solvers, lagrange_step, solve)
from pbdqp.scenes import grasp_points, load

QP_BACKENDS = ["proxsuite"] + sorted(qpsolvers.available_solvers)


class FixedTask(Task):
    def __init__(self, M, c, W):
        self.M, self.c, self.W = M, c, W

    def residual(self, state):
        return self.M, self.c, self.W


class FakeState:
    def __init__(self, n_u):
        self.n_u = n_u


def spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T + 0.1 * np.eye(n))


def random_step(rng, D_theta=4, D_x=4, D_y=4):
    """A well-posed step of the paper's shapes: J (D_x, D_θ), A^z (D_y, D_x), SPD weights."""
    J = rng.normal(size=(D_x, D_theta)) * 0.2
    Az = rng.normal(size=(D_y, D_x))
    W = [spd(rng, D_theta, 10 ** rng.uniform(0, 3)), spd(rng, D_x, 10 ** rng.uniform(0, 4)), spd(rng, D_y, 10 ** rng.uniform(0, 4))]
    c = [rng.normal(size=D_theta) * 0.05, rng.normal(size=D_x) * 0.01, rng.normal(size=D_y) * 0.01]
    return J, Az, c, W


def step_problem(J, Az, c, W):
    D = J.shape[1]
    return StepProblem([FixedTask(np.eye(D), c[0], W[0]), FixedTask(J, c[1], W[1]), FixedTask(Az @ J, c[2], W[2])])


@pytest.fixture(scope="module")
def random_steps():
    rng = np.random.default_rng(2007)
    return [random_step(rng) for _ in range(1000)]


@pytest.fixture(scope="module")
def chess():
    task = load("chess")
    return task, learn(task.demos)


def narrowed_limits(ref, robot):
    """Joint limits that the unconstrained reproduction leaves: the torso and right elbow ranges cut."""
    lower, upper = robot.lower.copy(), robot.upper.copy()
    span = ref.theta.max(0) - ref.theta.min(0)
    for j in (0, 4):
        lower[j] = ref.theta[:, j].min() + 0.3 * span[j]
        upper[j] = ref.theta[:, j].max() - 0.3 * span[j]
    theta0 = np.clip(ref.theta[0], lower, upper)
    return lower, upper, theta0


@pytest.fixture(scope="module")
def limited(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["test"]["positions"][1], hoap2)
    ref = reproduce(skill, hoap2, o, space="joint")
    lower, upper, theta0 = narrowed_limits(ref, hoap2)
    assert np.any(ref.theta < lower - 1e-3) or np.any(ref.theta > upper + 1e-3)
    return skill, o, lower, upper, theta0


def _step_qp(skill, robot, o, theta_prev, j, constraints):
    from pbdqp.control.metric import targets
    from pbdqp.qp.space import DecisionSpace
    from pbdqp.qp.state import StepState
    from pbdqp.qp.tasks import DampingTask, imitation_tasks

    tg = targets(skill)
    x, Jt = robot.hands_and_jacobian(theta_prev)
    xi = {"theta": tg.A["theta"].T @ (theta_prev - tg.mean["theta"]), "x": tg.A["x"].T @ (x - tg.mean["x"]),
          "y": tg.A["y"].T @ (x - o - tg.mean["y"])}
    state = StepState(j, theta_prev, x, Jt, DecisionSpace("joint", tg.A["theta"], 1e4), xi, tg, robot, float(skill.t[1] - skill.t[0]), np.zeros(6))
    return StepProblem(imitation_tasks() + [DampingTask(1e4)], constraints).qp(state)


def reproduce_clipped(skill, robot, o, lower, upper, theta0):
    theta = [theta0]
    for j in range(1, skill.T):
        problem = _step_qp(skill, robot, o, theta[-1], j, [])
        theta.append(np.clip(theta[-1] + solve(problem, "analytic").u, lower, upper))
    theta = np.array(theta)
    x = robot.hands(theta)
    return imitation_cost(skill, theta, x, x - o)[1]


@pytest.mark.parametrize("solver", QP_BACKENDS)
def test_every_backend_matches_analytic_on_1000_steps(random_steps, solver):
    state = FakeState(4)
    runner = Solver(solver)
    worst = 0.0
    for J, Az, c, W in random_steps:
        qp = step_problem(J, Az, c, W).qp(state)
        u_ref = lagrange_step(J, Az, c[0], c[1], c[2], *W)
        u = runner.solve(qp).u
        worst = max(worst, np.linalg.norm(u - u_ref) / np.linalg.norm(u_ref))
    assert worst <= 1e-6, f"{solver}: worst relative error {worst:.2e}"


@pytest.mark.parametrize("solver", QP_BACKENDS)
def test_explicit_form_through_every_backend(random_steps, solver):
    state = FakeState(4)
    for J, Az, c, W in random_steps[:20]:
        problem = step_problem(J, Az, c, W)
        z = solve(problem.qp(state, explicit=True), solver).u
        u_ref = lagrange_step(J, Az, c[0], c[1], c[2], *W)
        assert np.linalg.norm(z[:4] - u_ref) <= 1e-6 * np.linalg.norm(u_ref)


def test_unknown_solver_lists_available():
    with pytest.raises(ValueError, match="unknown or uninstalled solver 'gurobi'.*analytic.*proxsuite"):
        Solver("gurobi")


def test_analytic_refuses_inequalities():
    problem = StepProblem([FixedTask(np.eye(2), np.ones(2), np.eye(2))], [LinearInequality(np.eye(2), np.zeros(2))])
    with pytest.raises(ValueError, match="analytic solver handles no constraints"):
        solve(problem.qp(FakeState(2)), "analytic")


def test_available_solvers_include_analytic_and_proxsuite():
    names = available_solvers()
    assert names[:2] == ["analytic", "proxsuite"] and set(qpsolvers.available_solvers) <= set(names)


def test_a_bug_in_a_backend_propagates(random_steps, monkeypatch):
    """Only the backends' own errors become a failed step; a programming error is raised, also
    with a fallback configured."""
    J, Az, c, W = random_steps[0]
    problem = step_problem(J, Az, c, W).qp(FakeState(J.shape[1]))

    def broken(*args, **kwargs):
        return 1 / 0

    monkeypatch.setattr(qpsolvers, "solve_problem", broken)
    with pytest.raises(ZeroDivisionError):
        Solver("daqp", fallback="proxsuite").solve(problem)


def test_a_backend_error_is_a_failed_step(random_steps, monkeypatch):
    J, Az, c, W = random_steps[0]
    problem = step_problem(J, Az, c, W).qp(FakeState(J.shape[1]))

    def failing(*args, **kwargs):
        raise qpsolvers.SolverError("the backend gave up")

    monkeypatch.setattr(qpsolvers, "solve_problem", failing)
    with pytest.raises(SolverError, match="the backend gave up"):
        Solver("daqp").solve(problem)
    sol = Solver("daqp", fallback="proxsuite").solve(problem)
    assert "fallback proxsuite" in sol.status
    np.testing.assert_allclose(sol.u, Solver("analytic").solve(problem).u, rtol=1e-6, atol=1e-9)

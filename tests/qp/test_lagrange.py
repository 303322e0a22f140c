"""The controller (paper VI-C): analytic Lagrange solution vs every QP backend, constraints, KKT."""

import numpy as np
import pytest
import qpsolvers

from pbdqp import imitation_cost, learn, reproduce
from pbdqp.qp import NotPositiveDefiniteError, cholesky_solve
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


def test_lagrange_closed_form_is_the_stationary_point(random_steps):
    for J, Az, c, W in random_steps[:200]:
        u = lagrange_step(J, Az, c[0], c[1], c[2], *W)
        # ∇H = 0 (eqs. 14–17): W^θ(u − c1) + JᵀW^x(Ju − c2) + (AzJ)ᵀW^y(AzJu − c4) = 0
        g = W[0] @ (u - c[0]) + J.T @ W[1] @ (J @ u - c[1]) + (Az @ J).T @ W[2] @ (Az @ J @ u - c[2])
        assert np.linalg.norm(g) <= 1e-9 * (1 + np.linalg.norm(W[0] @ c[0]) + np.linalg.norm(J.T @ W[1] @ c[1]))
        # and the stacked least-squares problem gives the same u (independent solve)
        L = [np.linalg.cholesky(w).T for w in W]
        A = np.vstack([L[0], L[1] @ J, L[2] @ Az @ J])
        b = np.concatenate([L[0] @ c[0], L[1] @ c[1], L[2] @ c[2]])
        np.testing.assert_allclose(u, np.linalg.lstsq(A, b, rcond=None)[0], rtol=1e-8, atol=1e-12)


def test_explicit_lagrangian_form_equals_reduced_form(random_steps):
    state = FakeState(4)
    for J, Az, c, W in random_steps[:300]:
        problem = step_problem(J, Az, c, W)
        u = solve(problem.qp(state), "analytic").u
        explicit = problem.qp(state, explicit=True)
        # solve the KKT system of the equality-constrained form directly
        m = explicit.A.shape[0]
        K = np.block([[explicit.P, explicit.A.T], [explicit.A, np.zeros((m, m))]])
        z = np.linalg.solve(K, np.concatenate([-explicit.q, explicit.b]))
        np.testing.assert_allclose(z[:4], u, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(u, lagrange_step(J, Az, c[0], c[1], c[2], *W), rtol=1e-9, atol=1e-13)


def test_lagrange_step_shape_errors():
    J, Az = np.ones((3, 2)), np.ones((4, 3))
    W = lambda d: np.eye(d)
    with pytest.raises(ValueError, match="c2 must have shape"):
        lagrange_step(J, Az, np.zeros(2), np.zeros(2), np.zeros(4), W(2), W(3), W(4))
    with pytest.raises(ValueError, match="Az"):
        lagrange_step(J, np.ones((4, 2)), np.zeros(2), np.zeros(3), np.zeros(4), W(2), W(3), W(4))
    with pytest.raises(ValueError, match="not positive definite"):
        lagrange_step(J, Az, np.zeros(2), np.zeros(3), np.zeros(4), -W(2), W(3) * 0, W(4) * 0)


def test_cholesky_solve_batched_and_single(rng):
    A = rng.normal(size=(50, 6, 6))
    P = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(6)
    b = rng.normal(size=(50, 6))
    np.testing.assert_allclose(cholesky_solve(P, b), np.linalg.solve(P, b[:, :, None])[:, :, 0], rtol=1e-10)
    with pytest.raises(NotPositiveDefiniteError, match="batch entry"):
        cholesky_solve(-P, b)
    np.testing.assert_allclose(cholesky_solve(P[0], b[0]), np.linalg.solve(P[0], b[0]), rtol=1e-10)
    with pytest.raises(NotPositiveDefiniteError):
        cholesky_solve(-P[0], b[0])

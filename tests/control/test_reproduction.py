"""The controller (paper VI-C): analytic Lagrange solution vs every QP backend, constraints, KKT."""

import numpy as np
import pytest
import qpsolvers

from pbdqp import imitation_cost, reproduce
from pbdqp.qp import HalfSpace, InfeasibleStepError, JointLimits, LinearInequality, Solver, StepProblem, VelocityLimits, solve
from pbdqp.scenes import grasp_points
from learned import learned

QP_BACKENDS = ["proxsuite"] + sorted(qpsolvers.available_solvers)


@pytest.fixture(scope="module")
def chess():
    return learned("chess")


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
    ref = reproduce(skill, hoap2, o, space="joint", limits=False)
    lower, upper, theta0 = narrowed_limits(ref, hoap2)
    assert np.any(ref.theta < lower - 1e-3) or np.any(ref.theta > upper + 1e-3)
    return skill, o, lower, upper, theta0


def _step_qp(skill, robot, o, theta_prev, j, constraints):
    from pbdqp.control.agreement import agreed_targets
    from pbdqp.qp.space import DecisionSpace
    from pbdqp.qp.state import StepState
    from pbdqp.qp.tasks import DampingTask, imitation_tasks

    tg = agreed_targets(skill)  # the controller's weights (the demonstrated end, pbdqp.control.agreement)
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


@pytest.mark.parametrize("space", ["latent", "joint"])
@pytest.mark.parametrize("solver", QP_BACKENDS)
def test_reproduction_of_every_backend_equals_analytic(chess, hoap2, solver, space):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["test"]["positions"][1], hoap2)
    ref = reproduce(skill, hoap2, o, solver="analytic", space=space, limits=False)
    rep = reproduce(skill, hoap2, o, solver=solver, space=space, limits=False)
    np.testing.assert_allclose(rep.theta, ref.theta, atol=1e-6 * np.abs(ref.theta).max())
    np.testing.assert_allclose(rep.H, ref.H, rtol=1e-4, atol=1e-8)


@pytest.mark.parametrize("solver", QP_BACKENDS)
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_limits_respected_and_kkt_hold(limited, hoap2, solver):
    skill, o, lower, upper, theta0 = limited
    limits = JointLimits(lower=lower, upper=upper)
    rep = reproduce(skill, hoap2, o, solver=solver, space="joint", constraints=[limits], theta0=theta0, limits=False, phase=False)
    assert np.all(rep.theta >= lower - 1e-6) and np.all(rep.theta <= upper + 1e-6)
    assert rep.stats["n_active"].sum() > 0
    # KKT at every step, from an independent check: re-solve each step's QP and test stationarity,
    # primal feasibility and complementary slackness with the returned multipliers
    worst = 0.0
    for j in range(1, rep.theta.shape[0], 7):
        problem = _step_qp(skill, hoap2, o, rep.theta[j - 1], j, [limits])
        sol = Solver(solver).solve(problem)
        if solver != "proxsuite" and not np.isnan(sol.primal_residual):
            assert sol.primal_residual < 1e-6 and sol.dual_residual < 1e-6
        np.testing.assert_allclose(rep.theta[j], rep.theta[j - 1] + sol.u, atol=1e-6)
        z = sol.z
        assert z is not None, f"{solver} returned no multipliers"
        # measured on the cost scaled by its largest diagonal entry (as the backends see it)
        scale = np.abs(np.diag(problem.P)).max()
        stationarity = (problem.P @ sol.u + problem.q + problem.G.T @ z) / scale
        worst = max(worst, np.abs(stationarity).max())
        assert np.all(z / scale >= -1e-7)
        assert np.all(np.abs(z / scale * (problem.G @ sol.u - problem.h)) < 1e-6)
    assert worst < 1e-6


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_two_backends_agree_and_beat_clipping(limited, hoap2):
    skill, o, lower, upper, theta0 = limited
    limits = [JointLimits(lower=lower, upper=upper)]
    a = reproduce(skill, hoap2, o, solver="proxsuite", space="joint", constraints=limits, theta0=theta0, limits=False, phase=False)
    b = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=limits, theta0=theta0, limits=False, phase=False)
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-5)
    # at every state the QP step's cost is never above that of the analytic step clipped to the limits
    for j in range(1, a.theta.shape[0]):
        problem = _step_qp(skill, hoap2, o, a.theta[j - 1], j, [])
        u_free = solve(problem, "analytic").u
        u_clip = np.clip(a.theta[j - 1] + u_free, lower, upper) - a.theta[j - 1]
        u_qp = a.theta[j] - a.theta[j - 1]
        cost = lambda u: 0.5 * u @ problem.P @ u + problem.q @ u  # noqa: E731
        assert cost(u_qp) <= cost(u_clip) + 1e-9 * (1 + abs(cost(u_clip)))
    # and the metric H of the whole QP rollout is not above the clipped rollout's
    clipped = reproduce_clipped(skill, hoap2, o, lower, upper, theta0)
    assert a.H_mean <= clipped + 1e-9


def test_infeasible_constraints_are_named(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    G = np.zeros((2, 9))
    G[0, 0], G[1, 0] = 1.0, -1.0  # θ̇_torso ≤ −1 and θ̇_torso ≥ 1
    impossible = LinearInequality(G, np.array([-1.0, -1.0]), name="contradiction")
    with pytest.raises(InfeasibleStepError, match="step 1 .*contradiction"):
        reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[impossible], limits=False)
    with pytest.raises(InfeasibleStepError, match="contradiction"):
        reproduce(skill, hoap2, o, solver="proxsuite", space="joint", constraints=[impossible], limits=False)


@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
def test_half_space_keeps_hand_above_table(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    free = reproduce(skill, hoap2, o, space="joint", limits=False)
    height = free.x[:, 2].min() + 0.01
    # with a velocity limit (a trust region for the linearisation) the hand slides along the plane
    table = [HalfSpace("r_hand", [0, 0, 1], height), VelocityLimits(1.0)]
    rep = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=table, limits=False)
    assert rep.x[:, 2].min() >= height - 1e-3  # linearised per step: second-order error only
    assert np.any(rep.stats["n_active"] > 0)
    assert free.x[:, 2].min() < height - 5e-3


@pytest.mark.parametrize("space", ["latent", "joint"])
def test_hoisted_step_equals_generic_task_stack(chess, hoap2, space):
    """The hot path (t-only products hoisted) and the generic StepProblem of Task objects agree."""
    from pbdqp.qp import DampingTask, imitation_tasks

    task, skill = chess
    o = grasp_points(task.scene, task.scene["test"]["positions"][2], hoap2)
    fast = reproduce(skill, hoap2, o, space=space, limits=False)
    tasks = imitation_tasks() + ([DampingTask(1e4)] if space == "joint" else [])
    generic = reproduce(skill, hoap2, o, space=space, tasks=tasks, limits=False)
    np.testing.assert_allclose(fast.theta, generic.theta, atol=1e-10)
    np.testing.assert_allclose(fast.H, generic.H, rtol=1e-8)

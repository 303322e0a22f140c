"""The controller (paper VI-C): analytic Lagrange solution vs every QP backend, constraints, KKT."""

import numpy as np
import pytest
import qpsolvers
from steps import FakeState, FixedTask, step_problem

from pbdqp.qp import SolverError
from pbdqp.qp import LinearInequality, Solver, StepProblem, available_solvers, lagrange_step, solve
from learned import learned

QP_BACKENDS = ["proxsuite"] + sorted(qpsolvers.available_solvers)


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


def test_the_robots_own_velocity_limits_hold_in_the_compiled_and_the_python_step():
    from pbdqp import reproduce
    from pbdqp.qp import JointLimits, VelocityLimits
    from pbdqp.scenes import grasp_points, load

    task, skill = learned("panda_cube")
    robot = task.robot
    limits = VelocityLimits.from_robot(robot, fraction=0.3)  # 0.65–0.78 rad/s: active on this task
    np.testing.assert_allclose(limits.step_bounds(robot), 0.3 * robot.max_velocity)
    o = grasp_points(task.scene, [0.53, 0.03, 0.10], robot)
    free = reproduce(skill, robot, o, space="joint", constraints=[JointLimits(robot)])
    dt = skill.t[1] - skill.t[0]
    assert (np.abs(np.diff(free.theta, axis=0)) / dt > 0.3 * robot.max_velocity).any()  # the bound has teeth
    runs = [reproduce(skill, robot, o, space="joint", constraints=[JointLimits(robot), limits]),
            reproduce(skill, robot, o, space="joint", constraints=[JointLimits(robot), limits], solver="daqp",
                      engine="python")]
    for rep in runs:  # speeds computed from the returned joint trajectories
        assert np.all(np.abs(np.diff(rep.theta, axis=0)) / dt <= 0.3 * robot.max_velocity * (1 + 1e-6) + 1e-9)
    np.testing.assert_allclose(runs[0].theta, runs[1].theta, atol=1e-6)
    with pytest.raises(ValueError, match="bounds 7 joints; the robot has 9"):
        limits.step_bounds(load("chess").robot)

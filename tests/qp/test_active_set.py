"""The compiled dual active-set QP solver against daqp and proxsuite: random problems and every
step of the shipped tasks (u to 1e-8 and the same active rows), and infeasibility reported."""

import numpy as np
import pytest
import qpsolvers

from pbdqp import reproduce
from pbdqp.control.metric import targets
from pbdqp.qp import (DecisionSpace, JointLimits, SolverError, StepProblem, StepState, controller_tasks,
                      Solver, VelocityLimits)
from pbdqp.scenes import grasp_points
from learned import learned

pytest.importorskip("numba")


def active_rows(problem, u):
    return set(np.flatnonzero(problem.h - problem.G @ u <= 1e-9 * (1 + np.abs(problem.h))))


def random_problem(rng):
    """A strictly convex QP feasible by construction, often with many active, duplicated or
    parallel rows (joint-limit-like boxes next to general rows)."""
    n = int(rng.integers(2, 15))
    A = rng.normal(size=(n, n))
    P = A @ A.T + 10 ** rng.uniform(-2, 1) * np.eye(n)
    q = rng.normal(size=n) * 10 ** rng.uniform(-1, 1)
    x0 = rng.normal(size=n) * 0.3
    blocks = [rng.normal(size=(int(rng.integers(0, 2 * n)), n))]
    if rng.random() < 0.5:
        blocks.append(np.vstack([np.eye(n), -np.eye(n)]))
    if rng.random() < 0.3 and len(blocks[0]):
        blocks.append(blocks[0][:2])  # duplicated rows
    G = np.vstack(blocks) if sum(len(b) for b in blocks) else rng.normal(size=(1, n))
    h = G @ x0 + rng.uniform(0, 0.5, len(G)) * (rng.random(len(G)) < 0.7)  # some rows tight at x0
    return qpsolvers.Problem(P, q, G, h)


def test_equal_to_daqp_and_proxsuite_on_4000_random_problems():
    """daqp (an exact active-set method, primal tolerance 1e-12): the same u to 1e-8 and the same
    active rows. proxsuite (a proximal interior method) stops less sharp on active rows: the same u
    to 1e-6 whenever it reports a solution (it gives up on a few of these problems; measured
    side by side, its KKT residuals are then the larger ones, not ours)."""
    rng = np.random.default_rng(1983)
    ours, daqp, prox = Solver("active_set"), Solver("daqp"), Solver("proxsuite")
    prox_failures = 0
    for _ in range(4000):
        problem = random_problem(rng)
        u = ours.solve(problem).u
        v = daqp.solve(problem).u
        assert np.abs(u - v).max() <= 1e-8 * (1 + np.abs(v).max())
        assert active_rows(problem, u) == active_rows(problem, v)
        assert np.all(problem.G @ u <= problem.h + 1e-12 * (1 + np.abs(problem.h)))
        try:
            w = prox.solve(problem).u
        except SolverError:
            prox_failures += 1
            continue
        assert np.abs(u - w).max() <= 1e-6 * (1 + np.abs(w).max())
    assert prox_failures < 40


def test_infeasible_problems_are_reported():
    G = np.array([[1.0, 0.0], [-1.0, 0.0]])
    problem = qpsolvers.Problem(np.eye(2), np.zeros(2), G, np.array([-1.0, -1.0]))  # u0 ≤ −1 and u0 ≥ 1
    with pytest.raises(SolverError, match="infeasible"):
        Solver("active_set").solve(problem)
    with pytest.raises(TypeError, match="has no setting 'tolerance'"):
        Solver("active_set", settings={"tolerance": 1.0})


@pytest.mark.parametrize("name", ["chess", "bucket", "sugar_right", "panda_cube", "baxter_box"])
@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_every_step_of_the_shipped_tasks(name):
    """Each step QP of a joint-space rollout with (narrowed) joint limits and a velocity limit:
    the same u (1e-8) and the same active rows as daqp."""
    task, skill = learned(name)
    robot = task.robot
    free = reproduce(skill, robot, grasp_points(task.scene, task.scene["object"]["position"], robot), space="joint")
    span = free.theta.max(0) - free.theta.min(0)
    lower = np.maximum(robot.lower, free.theta.min(0) + 0.2 * span)
    upper = np.minimum(robot.upper, free.theta.max(0) - 0.2 * span)
    constraints = [JointLimits(lower=lower, upper=upper), VelocityLimits(1.5)]
    rep = reproduce(skill, robot, free.object_position, solver="daqp", space="joint", constraints=constraints,
                    theta0=np.clip(free.theta[0], lower, upper), engine="python")
    tg = targets(skill)
    space = DecisionSpace("joint", tg.A["theta"], 1e4)
    problem = StepProblem(controller_tasks(space), constraints)
    ours, daqp = Solver("active_set"), Solver("daqp")
    n_active = 0
    for j in range(1, skill.T):
        th = rep.theta[j - 1]
        x, J = robot.hands_and_jacobian(th)
        xi = {"theta": (th - tg.mean["theta"]) @ tg.A["theta"], "x": (x - tg.mean["x"]) @ tg.A["x"],
              "y": (x - rep.object_position - tg.mean["y"]) @ tg.A["y"]}
        qp = problem.qp(StepState(j, th, x, J, space, xi, tg, robot, float(skill.t[j] - skill.t[j - 1]), np.zeros_like(x)))
        u, v = ours.solve(qp).u, daqp.solve(qp).u
        np.testing.assert_allclose(u, v, atol=1e-8 * (1 + np.abs(v).max()))
        assert active_rows(qp, u) == active_rows(qp, v), j
        n_active += len(active_rows(qp, u))
    assert n_active > 0  # the limits were active at some steps

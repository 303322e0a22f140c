"""Whole-horizon optimisation: casadi kinematics against pinocchio, and never worse than greedy."""

import numpy as np
import pytest

from pbdqp import casadi_kinematics, learn, optimize_trajectory, reproduce
from pbdqp.qp import HalfSpace, JointLimits, VelocityLimits
from pbdqp.tasks import grasp_points, load


def test_casadi_kinematics_equal_pinocchio(hoap2, rng):
    f = casadi_kinematics(hoap2)
    for theta in rng.uniform(hoap2.lower, hoap2.upper, size=(100, 9)):
        x, J = f(theta)
        x0, J0 = hoap2.hands_and_jacobian(theta)
        np.testing.assert_allclose(np.array(x).ravel(), x0, atol=1e-10)
        np.testing.assert_allclose(np.array(J), J0, atol=1e-10)


@pytest.fixture(scope="module")
def skills():
    return {name: (load(name), learn(load(name).demos)) for name in ("chess", "bucket", "sugar_right")}


@pytest.mark.parametrize("name", ["chess", "bucket", "sugar_right"])
def test_horizon_never_worse_than_greedy(skills, hoap2, name):
    task, skill = skills[name]
    for k, p in enumerate(task.scene["test"]["positions"]):
        o = grasp_points(task.scene, p, hoap2)
        methods = ("qp", "nlp") if k == 0 else ("qp",)
        for method in methods:
            rep = optimize_trajectory(skill, hoap2, o, method=method, space="joint")
            greedy = reproduce(skill, hoap2, o, space="joint")
            H_greedy = greedy.H[1:].sum()
            assert rep.stats["H_greedy"] == pytest.approx(H_greedy, rel=1e-9)
            assert rep.stats["objective"] <= rep.stats["objective_greedy"] * (1 + 1e-9)
            assert rep.H[1:].sum() <= H_greedy * (1 + 1e-6) + 1e-9, (name, p, method)
            assert rep.theta.shape == greedy.theta.shape and np.all(np.isfinite(rep.H))


@pytest.mark.parametrize("method", ["qp", "nlp"])
def test_horizon_with_active_limits_is_strictly_better(skills, hoap2, method):
    task, skill = skills["chess"]
    o = grasp_points(task.scene, task.scene["test"]["positions"][1], hoap2)
    free = reproduce(skill, hoap2, o, space="joint")
    lower, upper = hoap2.lower.copy(), hoap2.upper.copy()
    upper[4] = np.percentile(free.theta[:, 4], 60)  # the right elbow may not bend as demonstrated
    constraints = [JointLimits(lower=lower, upper=upper), VelocityLimits(2.0)]
    greedy = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=constraints)
    rep = optimize_trajectory(skill, hoap2, o, method=method, space="joint", constraints=constraints)
    assert np.all(rep.theta <= upper + 1e-7) and np.all(rep.theta >= lower - 1e-7)
    assert np.all(np.abs(np.diff(rep.theta, axis=0)) <= 2.0 * (skill.t[1] - skill.t[0]) + 1e-7)
    assert rep.H[1:].sum() < 0.95 * greedy.H[1:].sum()


def test_horizon_half_space(skills, hoap2):
    task, skill = skills["chess"]
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    free = reproduce(skill, hoap2, o, space="joint")
    height = free.x[:, 2].min() + 0.003
    table = [HalfSpace("r_hand", [0, 0, 1], height), VelocityLimits(1.0)]
    rep = optimize_trajectory(skill, hoap2, o, method="nlp", space="joint", constraints=table)
    assert rep.x[1:, 2].min() >= height - 1e-5  # exact kinematics: the plane holds at every step (ipopt tolerance)
    greedy = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=table)
    assert rep.H[1:].sum() < greedy.H[1:].sum()


def test_bad_method_and_constraint(skills, hoap2):
    from pbdqp.qp import LinearInequality

    task, skill = skills["chess"]
    with pytest.raises(ValueError, match="method must be one of"):
        optimize_trajectory(skill, hoap2, [0.1, -0.08, -0.05], method="magic")
    with pytest.raises(ValueError, match="handles JointLimits, VelocityLimits and HalfSpace"):
        optimize_trajectory(skill, hoap2, [0.1, -0.08, -0.05], constraints=[LinearInequality(np.zeros((1, 9)), [1.0])])

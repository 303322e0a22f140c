"""Reliability: bad demonstrations, degenerate statistics, stressed controller, damaged files."""

import os
import pickle
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pbdqp import GMM, DemoSet, Skill, learn, precision, reproduce
from pbdqp.control.metric import MAX_PRECISION
from pbdqp.qp import JointLimits, LinearInequality
from pbdqp.scenes import grasp_points, load

# ---------------------------------------------------------------- property-based: learn on random data


@st.composite
def demo_sets(draw):
    """Random, often broken, demonstration sets of small size."""
    n = draw(st.integers(1, 4))
    T = draw(st.integers(1, 12))
    d_theta = draw(st.integers(1, 4))
    n_hands = draw(st.integers(1, 2))
    seed = draw(st.integers(0, 2 ** 16))
    rng = np.random.default_rng(seed)
    scale = draw(st.sampled_from([1e-3, 1.0, 1e3]))  # mm vs m vs km
    t = np.linspace(0, draw(st.floats(0.1, 5.0)), T)
    theta = np.cumsum(rng.normal(size=(n, T, d_theta)), axis=1) * 0.1
    x = np.cumsum(rng.normal(size=(n, T, 3 * n_hands)), axis=1) * 0.01 * scale
    h = (rng.random((n, T, n_hands)) > 0.5).astype(float)
    objects = rng.normal(size=(n, 3 * n_hands)) * scale
    defect = draw(st.sampled_from(["none", "nan", "inf", "constant_theta", "constant_x", "duplicate", "h_never_changes",
                                   "rank_deficient", "h_outside", "ragged"]))
    if defect == "nan":
        theta[rng.integers(n), rng.integers(T), 0] = np.nan
    elif defect == "inf":
        x[0, 0, 0] = np.inf
    elif defect == "constant_theta":
        theta[:] = 0.3
    elif defect == "constant_x":
        x[:] = x[0, 0]
    elif defect == "duplicate" and n >= 2:
        theta[1], x[1], h[1], objects[1] = theta[0], x[0], h[0], objects[0]
    elif defect == "h_never_changes":
        h[:] = 1.0
    elif defect == "rank_deficient":
        theta[:, :, :] = theta[:, :, :1]
    elif defect == "h_outside":
        h[0, 0, 0] = 0.5
    elif defect == "ragged":
        x = x[:, :-1] if T > 1 else x[:, :, :2]
    return t, theta, x, h, objects


@pytest.fixture(scope="module")
def chess():
    task = load("chess")
    return task, learn(task.demos)


class Boom:
    def __reduce__(self):
        return (os.system, ("echo pwned > pwned.txt",))


def test_unreachable_object_is_reported_not_crashed(chess, hoap2):
    task, skill = chess
    with pytest.warns(UserWarning, match="unreachable object"):
        rep = reproduce(skill, hoap2, grasp_points(task.scene, [0.6, -0.5, 0.3], hoap2), space="joint")
    assert np.all(np.isfinite(rep.theta)) and np.all(np.isfinite(rep.H))
    from pbdqp.scenes.evaluate import outcome

    res = outcome(rep, task.scene, hoap2)
    assert not res["grasp_reached"] and res["grasp_distance"]["r_hand"] > 0.1


def test_start_posture_at_the_limits(chess, hoap2):
    task, skill = chess
    theta0 = hoap2.upper.copy()
    rep = reproduce(skill, hoap2, grasp_points(task.scene, task.scene["object"]["position"], hoap2),
                    solver="daqp", space="joint", constraints=[JointLimits(hoap2)], theta0=theta0)
    assert np.all(rep.theta <= hoap2.upper + 1e-9) and np.all(rep.theta >= hoap2.lower - 1e-9)


def test_solver_failure_uses_the_configured_fallback(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    rep = reproduce(skill, hoap2, o, solver="osqp", space="joint", constraints=[JointLimits(hoap2)],
                    fallback="daqp", settings={"max_iter": 1})
    assert any("fallback daqp" in s for s in rep.stats["status"])
    ref = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[JointLimits(hoap2)])
    np.testing.assert_allclose(rep.theta, ref.theta, atol=1e-5)
    with pytest.raises(ValueError, match="step 1 of 99.*osqp"):
        reproduce(skill, hoap2, o, solver="osqp", space="joint", constraints=[JointLimits(hoap2)], settings={"max_iter": 1})


def test_infeasible_step_names_step_and_constraints(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    G = np.zeros((1, 9))
    never = LinearInequality(G, np.array([-1.0]), name="0 ≤ −1")
    with pytest.raises(ValueError, match=r"step 1 of 99: .*constraints: JointLimits, 0 ≤ −1"):
        reproduce(skill, hoap2, o, solver="proxsuite", space="joint", constraints=[JointLimits(hoap2), never])


def test_wrong_object_and_robot_shapes(chess, hoap2, tmp_path):
    task, skill = chess
    with pytest.raises(ValueError, match="object_position must have 3 values"):
        reproduce(skill, hoap2, [0.1, 0.2])
    with pytest.raises(ValueError, match="NaN"):
        reproduce(skill, hoap2, [0.1, np.nan, 0.0])
    with pytest.raises(ValueError, match="space must be one of"):
        reproduce(skill, hoap2, [0.1, 0.0, 0.0], space="cartesian")
    with pytest.raises(ValueError, match="unknown or uninstalled solver"):
        reproduce(skill, hoap2, [0.1, 0.0, 0.0], solver="cplex")


def test_slack_mode_reports_the_violation_instead_of_failing(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    G = np.zeros((2, 9))
    G[0, 0], G[1, 0] = 1.0, -1.0  # θ̇_torso ≤ −0.01 and θ̇_torso ≥ 0.01: contradictory
    contradiction = LinearInequality(G, np.array([-0.01, -0.01]), name="contradiction")
    with pytest.raises(ValueError, match="contradiction"):
        reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[contradiction])
    rep = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[contradiction], slack=10.0)
    assert np.all(np.isfinite(rep.theta))
    v = rep.stats["violation"]  # the two rows share the 0.02 conflict: the larger slack is in [0.01, 0.02]
    assert np.all(v >= 0.01 - 1e-6) and np.all(v <= 0.02 + 1e-6)
    feasible = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[JointLimits(hoap2)], slack=10.0)
    plain = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[JointLimits(hoap2)])
    assert feasible.stats["violation"].max() < 1e-9  # nothing to relax: same result as without slack
    np.testing.assert_allclose(feasible.theta, plain.theta, atol=1e-6)


def test_misspelled_keywords_and_settings_are_refused(chess, hoap2):
    from pbdqp import reproduce_batch

    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    with pytest.raises(TypeError, match="constrains"):
        reproduce(skill, hoap2, o, solver="daqp", constrains=[JointLimits(hoap2)])
    with pytest.raises(TypeError, match="constrains"):
        reproduce_batch(skill, hoap2, o[None], solver="daqp", constrains=[JointLimits(hoap2)])
    with pytest.raises(TypeError, match=r"solver 'proxsuite' has no setting 'eps_abz'.*eps_abs"):
        reproduce(skill, hoap2, o, solver="proxsuite", settings={"eps_abz": 1e-9})
    with pytest.raises(TypeError, match=r"solver 'analytic' has no setting 'eps_abs'"):
        reproduce(skill, hoap2, o, settings={"eps_abs": 1e-9})
    with pytest.raises(TypeError, match=r"solver 'daqp' has no setting 'primal_tl'"):
        reproduce_batch(skill, hoap2, o[None], solver="daqp", constraints=[JointLimits(hoap2)], settings={"primal_tl": 1})
    rep = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[JointLimits(hoap2)],
                    settings={"primal_tol": 1e-7})  # a real setting is taken
    assert np.all(rep.theta >= hoap2.lower - 1e-6)

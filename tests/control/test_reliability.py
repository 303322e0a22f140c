"""Reliability: bad demonstrations, degenerate statistics, stressed controller, damaged files."""


import numpy as np
import pytest

from pbdqp import reproduce
from pbdqp.qp import JointLimits, LinearInequality
from pbdqp.scenes import grasp_points
from learned import learned

# ---------------------------------------------------------------- property-based: learn on random data


@pytest.fixture(scope="module")
def chess():
    return learned("chess")


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
@pytest.mark.filterwarnings("ignore:unreachable object:UserWarning")  # expected: the object out of reach
def test_unreachable_object_is_reported_not_crashed(chess, hoap2):
    task, skill = chess
    with pytest.warns(UserWarning, match="unreachable object"):
        rep = reproduce(skill, hoap2, grasp_points(task.scene, [0.6, -0.5, 0.3], hoap2), space="joint", limits=False)
    assert np.all(np.isfinite(rep.theta)) and np.all(np.isfinite(rep.H))
    from pbdqp.scenes.evaluate import outcome

    res = outcome(rep, task.scene, hoap2)
    # the skill waited before the grasp while waiting brought the hand closer, then went on: the hand
    # closed far from the object, and the reproduction says which moment it missed and by how much
    assert not res["grasp_reached"] and res["grasp_distance"]["r_hand"] > 0.1
    assert rep.finished and not rep.reached and "the grasp at step" in rep.missed and " mm off" in rep.missed
    assert rep.t[-1] - rep.t[0] <= 1.5 * (skill.t[-1] - skill.t[0])
    clock = reproduce(skill, hoap2, grasp_points(task.scene, [0.6, -0.5, 0.3], hoap2), space="joint", limits=False, phase=False)
    assert outcome(clock, task.scene, hoap2)["grasp_distance"]["r_hand"] > 0.1  # on the clock it closes far from it


def test_millimetres_typed_for_metres_are_refused_in_the_api(chess, hoap2):
    """As the command line refuses it: an object 150 m away, named with its hand, distance, reach and
    the unit, by reproduce() and by reproduce_batch() (naming the context)."""
    from pbdqp import reproduce_batch

    task, skill = chess
    far = grasp_points(task.scene, [130.0, -70.0, -50.0], hoap2)
    with pytest.raises(ValueError, match=r"object_position: the point .* for hand 'r_hand' is 15\d\.\d m from the base of its "
                                         r"chain, 4\d\d× its reach of 0\.359 m: positions are in metres \(millimetres typed\?\)"):
        reproduce(skill, hoap2, far)
    near = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    with pytest.raises(ValueError, match=r"object_positions\[1\]: the point .* positions are in metres"):
        reproduce_batch(skill, hoap2, np.stack([near, far]))


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_start_posture_at_the_limits(chess, hoap2):
    task, skill = chess
    theta0 = hoap2.upper.copy()
    rep = reproduce(skill, hoap2, grasp_points(task.scene, task.scene["object"]["position"], hoap2),
                    solver="daqp", space="joint", constraints=[JointLimits(hoap2)], theta0=theta0, limits=False)
    assert np.all(rep.theta <= hoap2.upper + 1e-9) and np.all(rep.theta >= hoap2.lower - 1e-9)


def test_solver_failure_uses_the_configured_fallback(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    rep = reproduce(skill, hoap2, o, solver="osqp", space="joint", constraints=[JointLimits(hoap2)],
                    fallback="daqp", settings={"max_iter": 1}, limits=False)
    assert any("fallback daqp" in s for s in rep.stats["status"])
    ref = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[JointLimits(hoap2)], limits=False)
    np.testing.assert_allclose(rep.theta, ref.theta, atol=1e-5)
    with pytest.raises(ValueError, match="step 1 of 99.*osqp"):
        reproduce(skill, hoap2, o, solver="osqp", space="joint", constraints=[JointLimits(hoap2)], settings={"max_iter": 1}, limits=False)


def test_infeasible_step_names_step_and_constraints(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    G = np.zeros((1, 9))
    never = LinearInequality(G, np.array([-1.0]), name="0 ≤ −1")
    with pytest.raises(ValueError, match=r"step 1 of 99: .*constraints: JointLimits, 0 ≤ −1"):
        reproduce(skill, hoap2, o, solver="proxsuite", space="joint", constraints=[JointLimits(hoap2), never], limits=False)


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_wrong_object_and_robot_shapes(chess, hoap2, tmp_path):
    task, skill = chess
    with pytest.raises(ValueError, match="object_position must have 3 values"):
        reproduce(skill, hoap2, [0.1, 0.2], limits=False)
    with pytest.raises(ValueError, match="NaN"):
        reproduce(skill, hoap2, [0.1, np.nan, 0.0], limits=False)
    with pytest.raises(ValueError, match="space must be one of"):
        reproduce(skill, hoap2, [0.1, 0.0, 0.0], space="cartesian", limits=False)
    with pytest.raises(ValueError, match="unknown or uninstalled solver"):
        reproduce(skill, hoap2, [0.1, 0.0, 0.0], solver="cplex", limits=False)


def test_slack_mode_reports_the_violation_instead_of_failing(chess, hoap2):
    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    G = np.zeros((2, 9))
    G[0, 0], G[1, 0] = 1.0, -1.0  # θ̇_torso ≤ −0.01 and θ̇_torso ≥ 0.01: contradictory
    contradiction = LinearInequality(G, np.array([-0.01, -0.01]), name="contradiction")
    with pytest.raises(ValueError, match="contradiction"):
        reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[contradiction], limits=False)
    rep = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[contradiction], slack=10.0, limits=False)
    assert np.all(np.isfinite(rep.theta))
    v = rep.stats["violation"]  # the two rows share the 0.02 conflict: the larger slack is in [0.01, 0.02]
    assert np.all(v >= 0.01 - 1e-6) and np.all(v <= 0.02 + 1e-6)
    feasible = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[JointLimits(hoap2)], slack=10.0, limits=False)
    plain = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[JointLimits(hoap2)], limits=False)
    assert feasible.stats["violation"].max() < 1e-9  # nothing to relax: same result as without slack
    np.testing.assert_allclose(feasible.theta, plain.theta, atol=1e-6)


def test_misspelled_keywords_and_settings_are_refused(chess, hoap2):
    from pbdqp import reproduce_batch

    task, skill = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    with pytest.raises(TypeError, match="constrains"):
        reproduce(skill, hoap2, o, solver="daqp", constrains=[JointLimits(hoap2)], limits=False)
    with pytest.raises(TypeError, match="constrains"):
        reproduce_batch(skill, hoap2, o[None], solver="daqp", constrains=[JointLimits(hoap2)], limits=False)
    with pytest.raises(TypeError, match=r"solver 'proxsuite' has no setting 'eps_abz'.*eps_abs"):
        reproduce(skill, hoap2, o, solver="proxsuite", settings={"eps_abz": 1e-9}, limits=False)
    with pytest.raises(TypeError, match=r"solver 'analytic' has no setting 'eps_abs'"):
        reproduce(skill, hoap2, o, settings={"eps_abs": 1e-9}, limits=False)
    with pytest.raises(TypeError, match=r"solver 'daqp' has no setting 'primal_tl'"):
        reproduce_batch(skill, hoap2, o[None], solver="daqp", constraints=[JointLimits(hoap2)], settings={"primal_tl": 1}, limits=False)
    rep = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=[JointLimits(hoap2)],
                    settings={"primal_tol": 1e-7}, limits=False)  # a real setting is taken
    assert np.all(rep.theta >= hoap2.lower - 1e-6)


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: the start outside the demonstrated ones
def test_a_start_beyond_what_the_first_step_can_join_names_the_joint_and_theta0():
    """theta0 0.05 rad above a joint's upper limit (farther than one step at the limits' speeds): the
    error names theta0, the joint and the gap; 2 mrad above it is joined within the limits."""
    from pbdqp import InfeasibleStepError

    task, skill = learned("chess")
    robot, o = task.robot, task.demos.objects[0]
    theta0 = skill.demos.theta[0, 0].copy()
    theta0[2] = robot.upper[2] + 0.05
    with pytest.raises(InfeasibleStepError, match=rf"theta0 lies outside the joint limits: joint '{robot.joint_names[2]}' at "
                                                  r"[-0-9.]+ rad is 0\.0500 rad above its upper limit"):
        reproduce(skill, robot, o, theta0=theta0)
    theta0[2] = robot.upper[2] + 0.002
    rep = reproduce(skill, robot, o, theta0=theta0)
    assert np.all(rep.theta[1:, 2] <= robot.upper[2] + 1e-9)  # joined within the limits from the next posture on


@pytest.mark.parametrize("kw, said", [({"constraints": "JointLimits"}, r"constraints\[0\] is the class JointLimits, not an instance"),
                                      ({"extra_tasks": "JointTask"}, r"extra_tasks\[0\] is the class JointTask, not an instance")])
def test_a_class_given_for_an_instance_is_named(kw, said):
    from pbdqp import qp

    task, skill = learned("chess")
    (key, name), = kw.items()
    with pytest.raises(TypeError, match=said):
        reproduce(skill, task.robot, task.demos.objects[0], **{key: [getattr(qp, name)]})


def test_a_task_whose_weight_is_not_positive_semidefinite_is_named():
    """An extra task with W = −10⁶ I makes P indefinite: the step's error names the task and W's
    smallest eigenvalue (was "P is not positive definite" alone)."""
    from pbdqp import InfeasibleStepError
    from pbdqp.qp import Task

    class Rewarding(Task):
        name = "my posture"

        def residual(self, state):
            return np.eye(state.n_u), np.zeros(state.n_u), -1e6 * np.eye(state.n_u)

    task, skill = learned("chess")
    with pytest.raises(InfeasibleStepError, match=r"task 'my posture' \(Rewarding\): its weight W is not symmetric positive "
                                                  r"semidefinite \(smallest eigenvalue of its symmetric part -1e\+06\)"):
        reproduce(skill, task.robot, task.demos.objects[0], extra_tasks=[Rewarding()])

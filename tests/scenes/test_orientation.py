"""Hands held in position and orientation, on the Panda task panda_down (the gripper pointing down,
``rotation = [π, 0, 0]``): what the demonstrations hold, what the controllers reproduce at object
positions drawn at random inside the demonstrated spread, every controller path agreeing on the
orientation rows, and the refusals."""

import json
import shutil

import numpy as np
import pytest

from commands import run_cli
from pbdqp import Controller, DemoSet, Skill, optimize_trajectory, reproduce, reproduce_batch
from pbdqp.control.metric import imitation_cost
from pbdqp.kinematics import so3
from pbdqp.qp import JointLimits
from pbdqp.scenes import load, teach
from pbdqp.scenes.evaluate import closed_interval, outcome
from pbdqp.scenes.folders import scene_robot
from pbdqp.scenes.teacher import demonstrate
from learned import learn_once, learned

pytest.importorskip("cmeel", reason="example-robot-data is not installed (pip install \"pbdqp[robots]\")")

DOWN = so3.exp(np.array([np.pi, 0.0, 0.0]))  # the tool's z axis along −z


@pytest.fixture(scope="module")
def task():
    task, skill = learned("panda_down")
    return task, task.robot, skill


def inside_spread(task, n, seed):
    """n object positions drawn uniformly inside 80 % of the demonstrated spread."""
    scene = task.scene
    rng = np.random.default_rng(seed)
    centre, spread = np.array(scene["object"]["position"]), np.array(scene["object"]["spread"])
    return centre + rng.uniform(-0.8, 0.8, (n, 3)) * spread


def test_the_robot_holds_the_gripper_in_orientation(task):
    _, robot, skill = task
    assert robot.orientation == ["panda_hand_tcp"] and robot.n_x == 6
    assert skill.x.d == 6 and skill.y.d == 6  # x and y hold the rotation coordinates
    assert skill.robot["orientation"]["hands"] == ["panda_hand_tcp"]
    assert "orientation=['panda_hand_tcp']" in repr(skill.demos) and "orientation=['panda_hand_tcp']" in repr(robot)


def test_skills_and_demonstrations_with_orientation_round_trip(task, tmp_path):
    task_, robot, skill = task
    skill.save(tmp_path / "skill.npz")
    task_.demos.save(tmp_path / "demos.npz")
    again = Skill.load(tmp_path / "skill.npz")
    assert again.n_x == 6 and again.n_hands == 1
    np.testing.assert_array_equal(reproduce(again, robot, [0.5, 0.0, 0.1]).theta, reproduce(skill, robot, [0.5, 0.0, 0.1]).theta)
    demos = DemoSet.load(tmp_path / "demos.npz")
    assert demos.n_oriented == 1
    np.testing.assert_array_equal(demos.x, task_.demos.x)


def test_the_learned_covariance_couples_where_and_how_the_hand_is_held(task):
    """Σ̂^x (6 × 6 over position and orientation) is not block-diagonal, and its coupling changes
    over time: the largest position–orientation correlation exceeds 0.8 during the transport and
    stays below 0.6 at the start (the paper's GMR, unchanged, on the longer x)."""
    _, _, skill = task
    C = skill.reference("x").cov
    sd = np.sqrt(np.einsum("tii->ti", C))
    cross = np.abs(C[:, :3, 3:] / (sd[:, :3, None] * sd[:, None, 3:])).max(axis=(1, 2))
    assert cross[40:80].max() > 0.8 and cross[:5].max() < 0.6


def test_the_demonstrations_hold_the_gripper_down_within_3_degrees(task):
    """From the approach keyframe (time 0.35 of each demonstration, warped and jittered: from step
    40 of 100 on) to the end the gripper points down within 3°; it starts turned away from it, as
    the start postures hold it (so pointing down is what the demonstrations teach)."""
    task_, robot, _ = task
    demos = task_.demos
    _, R, _, _ = robot.hand_poses(demos.theta.reshape(-1, robot.n_joints))
    angle = np.degrees(so3.angle(R[:, 0], DOWN)).reshape(demos.n, demos.T)
    assert angle[:, 40:].max() <= 3.0
    assert angle[:, 0].min() >= 5.0
    # the recorded orientation rows are the FK's of the recorded θ
    np.testing.assert_allclose(robot.orientations(demos.x)[..., 0, :, :], R[:, 0].reshape(demos.n, demos.T, 3, 3), atol=1e-9)


@pytest.mark.parametrize("controller", ["paper", "joint QP with limits"])
def test_random_positions_grasp_within_1cm_and_5_degrees_and_reach_the_goal(task, controller):
    task_, robot, skill = task
    kw = {} if controller == "paper" else dict(space="joint", constraints=[JointLimits(robot)])
    for o in inside_spread(task_, 6, seed=2027):
        rep = reproduce(skill, robot, o, **kw)
        out = outcome(rep, task_.scene, robot)
        assert out["grasp_distance"]["panda_hand_tcp"] <= 0.01, (controller, o, out)
        assert out["grasp_angle"]["panda_hand_tcp"] <= 5.0, (controller, o, out)
        assert out["goal_distance"]["panda_hand_tcp"] <= 0.01, (controller, o, out)
        # the reported angle is the FK's: pinocchio's rotation at the grasp step against [π, 0, 0]
        i = closed_interval(rep.h[:, 0])[0]
        R = robot.hand_poses(rep.theta[i])[1][0]
        assert abs(np.degrees(so3.angle(R, DOWN)) - out["grasp_angle"]["panda_hand_tcp"]) <= 1e-6
        if controller != "paper":
            assert out["limits_respected"]


def test_every_path_agrees_on_the_orientation_rows(task):
    """compiled = Python step (reproduce), numba = numpy = single (reproduce_batch), every QP
    backend = the active set with limits, the compiled tick = its Python twin, and the horizon's
    casadi NLP starts from and improves on the greedy plan."""
    task_, robot, skill = task
    O = inside_spread(task_, 3, seed=7)
    for space in ("latent", "joint"):
        a = reproduce(skill, robot, O[0], space=space, engine="auto")
        b = reproduce(skill, robot, O[0], space=space, engine="python")
        np.testing.assert_allclose(a.theta, b.theta, atol=1e-9)
        np.testing.assert_allclose(a.H, b.H, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(a.x, np.array([robot.hands(th) for th in a.theta]), atol=1e-10)  # pinocchio
        single = np.stack([reproduce(skill, robot, o, space=space).theta for o in O])
        for engine in ("numba", "numpy"):
            np.testing.assert_allclose(reproduce_batch(skill, robot, O, space=space, engine=engine).theta, single, atol=1e-8)
    limits = [JointLimits(robot)]
    ref = reproduce(skill, robot, O[1], space="joint", constraints=limits, solver="active_set", limits=False)
    for solver in ("proxsuite", "daqp", "clarabel", "osqp"):
        other = reproduce(skill, robot, O[1], space="joint", constraints=limits, solver=solver, limits=False)
        np.testing.assert_allclose(other.x, ref.x, atol=1e-6)  # the hands, orientation coordinates included
        # θ: the null space of the pose drifts within the first-order OSQP's tolerance
        np.testing.assert_allclose(other.theta, ref.theta, atol=1e-3 if solver == "osqp" else 1e-5)
    compiled, python = (Controller(skill, robot, space="joint", constraints=limits, engine=e, solver=s)
                        for e, s in (("auto", "auto"), ("python", "daqp")))
    theta = compiled.reset(O[2])
    python.reset(O[2])
    rng = np.random.default_rng(1)
    while not compiled.done:
        measured = robot.clip(theta + rng.normal(0, 0.01, robot.n_joints))
        theta = compiled.step(measured)
        np.testing.assert_allclose(theta, python.step(measured), atol=1e-8)
    greedy = reproduce(skill, robot, O[2])
    horizon = optimize_trajectory(skill, robot, O[2], method="nlp", iterations=5)
    H_horizon = imitation_cost(skill, horizon.theta, horizon.x, horizon.y)[1]
    assert H_horizon <= imitation_cost(skill, greedy.theta, greedy.x, greedy.y)[1] + 1e-6
    assert abs(H_horizon - horizon.H_mean) <= 1e-6 * max(1.0, H_horizon)  # its x and y are the FK's


def test_run_reports_the_grasp_turn(tmp_path):
    root = tmp_path / "tasks"
    (root / "panda_down").mkdir(parents=True)
    shutil.copy(load("panda_down").path / "scene.toml", root / "panda_down" / "scene.toml")
    shutil.copy(load("panda_down").demos_path, root / "panda_down" / "demos.npz")
    proc = run_cli("run", "panda_down", "--tasks", root, "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    assert "grasp turn [deg]" in proc.stdout
    results = json.loads((tmp_path / "out" / "panda_down" / "results.json").read_text())
    assert all(r["grasp_angle"]["panda_hand_tcp"] <= 5.0 for r in results["results"])


def test_the_teacher_turns_keyframe_rotations_with_their_frame():
    """A rotation given in the object frame turns with the object: at the grasp the gripper is the
    object's yaw R_z(ψ) applied to the keyframe's rotation, within the keyframe tolerance (1°)."""
    task = load("panda_down")
    scene = json.loads(json.dumps(task.scene))
    for kf in scene["keyframes"]:
        kf["frame"] = "object" if kf["time"] < 0.6 else kf["frame"]
    robot = task.robot
    yaw = 0.3
    t, theta, h, o, target = demonstrate(scene, robot, np.random.default_rng(0), object_position=[0.5, 0.0, 0.1], object_yaw=yaw)
    grasp = int(np.flatnonzero(h[:, 0] > 0.5)[0])
    R = robot.hand_poses(theta[grasp])[1][0]
    wanted = so3.exp(np.array([0.0, 0.0, yaw])) @ DOWN
    assert np.degrees(so3.angle(R, wanted)) <= 1.0


def test_refusals(task, tmp_path):
    task_, robot, skill = task
    scene = json.loads(json.dumps(task_.scene))
    # a rotation for a hand the robot does not hold in orientation
    plain_spec = {k: v for k, v in scene["robot"].items() if k != "orientation"}
    plain = scene_robot({"name": "p", "robot": plain_spec}, task_.path)
    with pytest.raises(ValueError, match="gives a rotation, but the robot holds no hand in orientation"):
        teach(scene, plain, n=2)
    bad = json.loads(json.dumps(scene))
    bad["keyframes"][0]["rotation"] = [3.1, 0.0]
    with pytest.raises(ValueError, match=r"rotation vector \[rx, ry, rz\]"):
        teach(bad, robot, n=2)
    # a skill held in orientation used with the position-only robot
    with pytest.raises(ValueError, match="orientation"):
        reproduce(skill, plain, [0.5, 0.0, 0.1])
    # turning task frames are refused with orientation coordinates (demonstrations and contexts)
    demos = task_.demos
    frames = {"object": np.tile(np.eye(4), (demos.n, 1, 1))}
    frames["object"][:, :3, 3] = demos.objects
    turned = {"object": frames["object"].copy()}
    turned["object"][:, :3, :3] = so3.exp(np.array([0.0, 0.0, 0.2]))
    with pytest.raises(ValueError, match="orientation with task frames that turn"):
        demos.replace(frames=turned)
    tp = learn_once(demos.replace(frames={**frames, "goal": frames["object"].copy()}))
    pose = np.eye(4)
    pose[:3, :3] = so3.exp(np.array([0.0, 0.0, 0.2]))
    pose[:3, 3] = [0.5, 0.0, 0.1]
    with pytest.raises(ValueError, match="cannot turn"):
        reproduce(tp, robot, None, frames={"object": pose, "goal": np.eye(4)})
    # demonstrations that turn the hand near a half turn from its rest orientation
    upside = scene_robot({"name": "u", "robot": dict(scene["robot"], rest=[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785 - 2.9])},
                         task_.path)
    with pytest.raises(ValueError, match="turns 1[0-9][0-9]° from its orientation at the rest posture"):
        DemoSet.from_recordings([(np.linspace(0, 1, 20), np.tile(robot.rest, (20, 1)), np.zeros((20, 1)))] * 2,
                                np.zeros((2, 3)), upside, T=10)
    # a skill without a robot record is still checked by its hand coordinates
    anonymous = learn_once(DemoSet(demos.t, demos.theta, demos.x, demos.h, demos.objects))
    with pytest.raises(ValueError, match=r"made for 1 hands held in orientation \(6 hand coordinates\); the robot holds none"):
        reproduce(anonymous, plain, [0.5, 0.0, 0.1])
    # x with orientation rows that the recorded robot does not have
    with pytest.raises(ValueError, match="orientation coordinates for 1 hands but the recorded robot holds 0"):
        DemoSet(demos.t, demos.theta, demos.x, demos.h, demos.objects, dict(demos.meta, robot=plain.identity()))


def test_two_hands_held_in_orientation_in_the_teacher():
    """Baxter with both grippers held (listed in reverse order): each hand's orientation targets use
    its own reference, the inverse kinematics tracks all 12 coordinates, and without rotation
    keyframes each gripper keeps its start orientation."""
    task = load("baxter_box")
    scene = json.loads(json.dumps(task.scene))
    scene["robot"]["orientation"] = scene["robot"]["hands"][::-1]
    robot = scene_robot(scene, task.path)
    assert robot.orientation == robot.hand_names and robot.n_x == 12
    t, theta, h, o, target = demonstrate(scene, robot, np.random.default_rng(4))
    assert target.shape == (len(t), 12)
    x = robot.hands(theta)
    assert np.abs(x - target).max() <= 0.005
    R = robot.hand_poses(theta)[1]
    assert np.degrees(so3.angle(R, R[:1])).max() <= 1.0

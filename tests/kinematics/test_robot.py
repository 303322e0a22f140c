"""HOAP-2 kinematics against hand computations from the URDF numbers and finite differences."""

import numpy as np
import pytest

from pbdqp import Robot

SHOULDER_R = np.array([-0.034, -0.0995, 0.090])  # the URDF's shoulder (Webots HOAP-2 model)
UPPER_ARM, FOREARM = 0.101, 0.120


def random_configs(robot, rng, n):
    return rng.uniform(robot.lower, robot.upper, size=(n, robot.n_joints))


PLANAR = """<?xml version="1.0"?>
<robot name="planar">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="l1"/>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="l2"/>
  <joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>
  <link name="tip"/>
</robot>
"""





def test_joint_order_and_limits(hoap2):
    assert hoap2.joint_names == [
        "torso_pitch", "r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow",
        "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow"]
    np.testing.assert_allclose(hoap2.lower[:5], [-0.0175, -1.5882, -1.6755, -1.5882, -2.0071])
    np.testing.assert_allclose(hoap2.upper[:5], [1.5708, 2.6354, 0.0175, 1.5882, 0.0175])
    np.testing.assert_allclose(hoap2.lower[6], -0.0175)
    np.testing.assert_allclose(hoap2.upper[6], 1.6755)


def test_zero_pose_arms_straight_forward(hoap2):
    x = hoap2.hands(np.zeros(9))
    np.testing.assert_allclose(x[:3], SHOULDER_R + [UPPER_ARM + FOREARM, 0, 0], atol=1e-12)
    np.testing.assert_allclose(x[3:], SHOULDER_R * [1, -1, 1] + [UPPER_ARM + FOREARM, 0, 0], atol=1e-12)


def test_right_shoulder_in_paper_map_frame(hoap2):
    # The paper's map frame is (x1, x2) = (-y, x) in mm; its right shoulder is at (100, -35).
    # At zero pose, with the upper arm pitched straight down, the hand is below the shoulder, so
    # the shoulder is the hand's (x, y) when the whole arm hangs (pitch +90 deg).
    theta = np.zeros(9)
    theta[1] = np.pi / 2
    x = hoap2.hands(theta)[:3]
    x1, x2 = -x[1] * 1000, x[0] * 1000
    assert abs(x1 - 100) <= 2 and abs(x2 - (-35)) <= 2
    assert x[2] == pytest.approx(SHOULDER_R[2] - UPPER_ARM - FOREARM, abs=1e-12)


def test_torso_pitch_bends_forward(hoap2):
    # Positive torso pitch tips the chest forward: arms held straight forward go down and forward
    # (rotation about +y by 0.5 rad of the zero-pose hand point, computed by hand).
    theta = np.zeros(9)
    theta[0] = 0.5
    hand0 = SHOULDER_R + [UPPER_ARM + FOREARM, 0, 0]
    c, s = np.cos(0.5), np.sin(0.5)
    expected = [c * hand0[0] + s * hand0[2], hand0[1], -s * hand0[0] + c * hand0[2]]
    np.testing.assert_allclose(hoap2.hands(theta)[:3], expected, atol=1e-12)
    assert expected[2] < hand0[2]


def test_rest_pose_hands_below_shoulders(hoap2):
    x = hoap2.hands(hoap2.rest)
    assert x[2] < SHOULDER_R[2] - 0.1 and x[5] < SHOULDER_R[2] - 0.1
    assert np.all(hoap2.rest >= hoap2.lower) and np.all(hoap2.rest <= hoap2.upper)


def test_jacobian_matches_central_differences(hoap2, rng):
    eps = 1e-6
    for theta in random_configs(hoap2, rng, 100):
        J = hoap2.jacobian(theta)
        fd = np.empty_like(J)
        for i in range(9):
            e = np.zeros(9)
            e[i] = eps
            fd[:, i] = (hoap2.hands(theta + e) - hoap2.hands(theta - e)) / (2 * eps)
        np.testing.assert_allclose(J, fd, atol=1e-6)


def test_batch_equals_single(hoap2, rng):
    thetas = random_configs(hoap2, rng, 50)
    xb, Jb = hoap2.hands_and_jacobian(thetas)
    assert xb.shape == (50, 6) and Jb.shape == (50, 6, 9)
    np.testing.assert_allclose(hoap2.hands(thetas), xb)
    np.testing.assert_allclose(hoap2.jacobian(thetas), Jb)
    for k in range(50):
        np.testing.assert_allclose(hoap2.hands(thetas[k]), xb[k], atol=1e-14)
        np.testing.assert_allclose(hoap2.jacobian(thetas[k]), Jb[k], atol=1e-14)


def test_left_arm_mirrors_right(hoap2, rng):
    for theta in random_configs(hoap2, rng, 20):
        right = theta[1:5]
        mirrored = theta.copy()
        mirrored[5:9] = right * [1, -1, -1, 1]  # pitch and elbow keep their sign; roll and yaw flip
        x = hoap2.hands(mirrored)
        np.testing.assert_allclose(x[3:], x[:3] * [1, -1, 1], atol=1e-14)


def test_inputs_not_modified(hoap2):
    theta = np.full(9, 0.1)
    before = theta.copy()
    hoap2.hands_and_jacobian(theta)
    np.testing.assert_array_equal(theta, before)


@pytest.mark.parametrize("theta, words", [
    (np.zeros(8), "9 joint values"),
    (np.array([0.0] * 8 + [np.nan]), "NaN"),
    (np.zeros((2, 3, 9)), "dimensions"),
    ("abc", "numeric"),
])
def test_bad_theta(hoap2, theta, words):
    with pytest.raises(ValueError, match=words):
        hoap2.hands(theta)


def test_unknown_hand_and_bad_urdf(tmp_path):
    from pbdqp.util.resources import robot_path
    with pytest.raises(ValueError, match="unknown hand frame 'nose'"):
        Robot.from_urdf(robot_path(), hands=("r_hand", "nose"))
    with pytest.raises(FileNotFoundError, match="not found"):
        Robot.from_urdf(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'>")
    with pytest.raises(ValueError, match="cannot read URDF"):
        Robot.from_urdf(bad)


def test_two_link_planar_arm_closed_form(tmp_path, rng):
    path = tmp_path / "planar.urdf"
    path.write_text(PLANAR)
    robot = Robot.from_urdf(path, hands=("tip",))
    assert robot.n_joints == 2 and robot.n_hands == 1
    for q1, q2 in rng.uniform(-3, 3, size=(20, 2)):
        expected = [0.3 * np.cos(q1) + 0.2 * np.cos(q1 + q2), 0.3 * np.sin(q1) + 0.2 * np.sin(q1 + q2), 0]
        np.testing.assert_allclose(robot.hands([q1, q2]), expected, atol=1e-14)
        J = [[-0.3 * np.sin(q1) - 0.2 * np.sin(q1 + q2), -0.2 * np.sin(q1 + q2)],
             [0.3 * np.cos(q1) + 0.2 * np.cos(q1 + q2), 0.2 * np.cos(q1 + q2)], [0, 0]]
        np.testing.assert_allclose(robot.jacobian([q1, q2]), J, atol=1e-14)


def test_max_velocity_is_the_urdfs_limit_of_each_joint_in_the_order_of_theta():
    import xml.etree.ElementTree as ET

    from pbdqp.scenes import load

    for robot in (Robot.hoap2(), load("panda_cube").robot, load("baxter_box").robot):
        root = ET.parse(robot.urdf_path).getroot()
        given = {j.get("name"): float(j.find("limit").get("velocity")) for j in root.iter("joint")
                 if j.find("limit") is not None and j.find("limit").get("velocity")}
        assert robot.max_velocity.shape == (robot.n_joints,)
        assert list(robot.max_velocity) == [given[j] for j in robot.joint_names]

"""The compiled frame kinematics and SE(3) logarithm (pbdqp.kinematics.frames) against pinocchio,
and Jlog₆ against finite differences where pinocchio's own closed form loses its digits."""

import numpy as np
import pinocchio as pin
import pytest

from pbdqp import Robot
from pbdqp.kinematics import compiled
import urdfs

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba not installed")


def poses(rng, angles, count=30):
    for angle in angles:
        for _ in range(count):
            axis = rng.normal(size=3)
            yield pin.exp3(angle * axis / np.linalg.norm(axis)), rng.normal(size=3)


def test_log6_and_jlog6_are_pinocchios(rng):
    from pbdqp.kinematics.frames import jlog6, log6

    e, J, C = np.empty(6), np.empty((6, 6)), np.empty((3, 3))
    for R, p in poses(rng, [1e-9, 1e-6, 0.05, 0.5, 1.5, 2.5, 3.1]):
        log6(R, p, e)
        jlog6(R, p, J, C)
        np.testing.assert_allclose(e, pin.log6(pin.SE3(R, p)).vector, atol=1e-11)
        np.testing.assert_allclose(J, pin.Jlog6(pin.SE3(R, p)), atol=1e-10)


def test_jlog6_is_the_derivative_of_log6_at_small_angles(rng):
    """Between 1e-4 and 1e-2 rad pinocchio's Jlog₆ is off by up to 1e-4 (its closed form's β′ loses its
    digits to cancellation); the series used there agrees with central differences of log₆."""
    from pbdqp.kinematics.frames import jlog6

    J, C, h = np.empty((6, 6)), np.empty((3, 3)), 1e-6
    for R, p in poses(rng, [1e-4, 3e-4, 1e-3, 5e-3, 1e-2, 2e-2], count=10):
        M = pin.SE3(R, p)
        fd = np.stack([(pin.log6(M * pin.exp6(h * d)).vector - pin.log6(M * pin.exp6(-h * d)).vector) / (2 * h)
                       for d in np.eye(6)], axis=1)
        jlog6(R, p, J, C)
        np.testing.assert_allclose(J, fd, atol=5e-9)


@pytest.mark.parametrize("name", list(urdfs.ROBOTS) + ["hoap2"])
def test_frame_kinematics_are_pinocchios(name, tmp_path, rng):
    """Any frame, not only the hands: every link of the kinematics tests' robots (their unusual joints
    and HOAP-2), poses and local Jacobians, equal to pinocchio's to 1e-12."""
    from pbdqp.kinematics.frames import frame_kinematics, frame_work

    if name == "hoap2":
        robot = Robot.hoap2()
    else:
        path, joints, hands = urdfs.write(name, tmp_path)
        robot = Robot.from_urdf(path, joints=joints, hands=hands)
    names = [f.name for f in robot.model.frames if f.type == pin.FrameType.BODY]
    frames = [robot.frame_id(f) for f in names]
    assert len(frames) > robot.n_hands
    tree = robot.frame_tree(frames)
    work = frame_work(tree, robot.n_joints)
    for _ in range(10):
        theta = rng.uniform(robot.lower, robot.upper)
        frame_kinematics(theta, *tree.arrays(), *work)
        placements, jacobians = robot.frame_kinematics(theta, frames)
        for h, (T, J) in enumerate(zip(placements, jacobians)):
            np.testing.assert_allclose(work[6][h], T.rotation, atol=1e-12)
            np.testing.assert_allclose(work[2][3 * h:3 * h + 3], T.translation, atol=1e-12)
            np.testing.assert_allclose(work[7][h], J, atol=1e-12)


def test_a_hand_fixed_to_the_world_is_refused(tmp_path):
    """A hand no joint moves (the base link) is refused by name (the hands' evaluators hang every
    hand on a joint); as a frame task's frame it is its placement, with a zero Jacobian."""
    path, _, _ = urdfs.write("two_hands", tmp_path)
    with pytest.raises(ValueError, match=r"hand frames \['base'\] are fixed to the world"):
        Robot.from_urdf(path, hands=["base"])

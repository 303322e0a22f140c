"""Every kinematics evaluator built from the one KinematicTree equals pinocchio (to 1e-10) on robots
with unusual joints and on HOAP-2; pinocchio's Jacobian equals finite differences."""

import numpy as np
import pytest

import urdfs
from pbdqp import Robot
from pbdqp.kinematics import batch, compiled
from pbdqp.kinematics.symbolic import casadi_kinematics

NAMES = list(urdfs.ROBOTS) + ["hoap2"]


def make_robot(name, folder):
    if name == "hoap2":
        return Robot.hoap2()
    path, joints, hands = urdfs.write(name, folder)
    return Robot.from_urdf(path, joints=joints, hands=hands)


@pytest.fixture(params=NAMES)
def robot(request, tmp_path):
    return make_robot(request.param, tmp_path)


def samples(robot, rng, n=40):
    return rng.uniform(robot.lower, robot.upper, size=(n, robot.n_joints))


def reference(robot, thetas):
    """pinocchio, one configuration at a time."""
    pairs = [robot.hands_and_jacobian(th) for th in thetas]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def test_pinocchio_jacobian_equals_finite_differences(robot, rng):
    for th in samples(robot, rng, 10):
        J = robot.jacobian(th)
        fd = np.column_stack([(robot.hands(th + e) - robot.hands(th - e)) / 2e-6 for e in np.eye(robot.n_joints) * 1e-6])
        np.testing.assert_allclose(J, fd, atol=1e-7)


def test_numpy_batch_evaluator_equals_pinocchio(robot, rng):
    thetas = samples(robot, rng)
    x_ref, J_ref = reference(robot, thetas)
    x, J = batch.forward(robot.tree, thetas, jacobian=True)
    np.testing.assert_allclose(x, x_ref, atol=1e-10)
    np.testing.assert_allclose(J, J_ref, atol=1e-10)
    np.testing.assert_allclose(robot.hands(thetas), x_ref, atol=1e-10)  # the public batch path


@pytest.mark.skipif(not compiled.available(), reason="numba is not installed")
def test_compiled_evaluator_equals_pinocchio(robot, rng):
    arrays = robot.tree.arrays()
    nt, m = len(arrays[0]), 3 * robot.n_hands
    work = [np.empty((nt, 3, 3)), np.empty((nt, 3)), np.empty(m), np.empty((m, robot.n_joints)),
            np.empty((3, 3)), np.empty((3, 3))]
    thetas = samples(robot, rng)
    x_ref, J_ref = reference(robot, thetas)
    for k, th in enumerate(thetas):
        compiled.hand_kinematics(th, *arrays, *work)
        np.testing.assert_allclose(work[2], x_ref[k], atol=1e-10)
        np.testing.assert_allclose(work[3], J_ref[k], atol=1e-10)


@pytest.mark.skipif(not compiled.available(), reason="numba is not installed")
def test_compiled_shortcuts_equal_the_general_formulas(tmp_path, rng):
    """The compiled evaluator's shortcuts (a placement rotation that is the identity, an axis ±e_i:
    KinematicTree.shortcuts) give what its general products and Rodrigues' formula give, to the
    rounding of c + (1 − c), on every robot; and they are taken where they should be."""
    taken = {}
    for name in NAMES:
        robot = make_robot(name, tmp_path)
        arrays = robot.tree.arrays()
        general = arrays[:-1] + (np.array([[0, -1, 1]] * len(arrays[0]), dtype=np.int64),)  # no shortcut anywhere
        nt, m = len(arrays[0]), robot.n_x
        fast, slow = ([np.empty((nt, 3, 3)), np.empty((nt, 3)), np.empty(m), np.empty((m, robot.n_joints)),
                       np.empty((3, 3)), np.empty((3, 3))] for _ in range(2))
        for th in samples(robot, rng, 20):
            compiled.hand_kinematics(th, *arrays, *fast)
            compiled.hand_kinematics(th, *general, *slow)
            for a, b in zip(fast[:4], slow[:4]):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)
        taken[name] = arrays[-1]
    hoap2 = taken["hoap2"]
    assert hoap2[:, 0].all() and (hoap2[:, 1] >= 0).all()  # every HOAP-2 joint: placed without rotation, about a coordinate axis
    every = np.concatenate(list(taken.values()))
    assert (every[:, 0] == 0).any() and (every[:, 1] < 0).any() and (every[:, 2] == -1).any()  # the general paths and −e_i run too


def test_casadi_evaluator_equals_pinocchio(robot, rng):
    f = casadi_kinematics(robot)
    thetas = samples(robot, rng, 15)
    x_ref, J_ref = reference(robot, thetas)
    for k, th in enumerate(thetas):
        x, J = f(th)
        np.testing.assert_allclose(np.array(x).ravel(), x_ref[k], atol=1e-10)
        np.testing.assert_allclose(np.array(J), J_ref[k], atol=1e-10)


def test_aligned_axis_keeps_the_sign(tmp_path):
    robot = make_robot("negative_axes", tmp_path)
    got = [robot.tree.aligned_axis(k) for k in range(len(robot.tree.parent))]
    assert got == [(2, -1.0), (1, -1.0), (0, -1.0), (1, -1.0)]
    assert make_robot("unaligned_rpy", tmp_path).tree.aligned_axis(0) == (-1, 0.0)

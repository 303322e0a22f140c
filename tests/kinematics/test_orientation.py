"""Hand orientations (the first layer of hands held in position and orientation): the rotation
vector's exponential, logarithm and Jacobians against scipy and finite differences, and the hand
frames' rotations and angular Jacobians of every evaluator against pinocchio on unusual robots."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import urdfs
from pbdqp import Robot
from pbdqp.kinematics import so3

NAMES = list(urdfs.ROBOTS) + ["hoap2"]


def random_vectors(rng, n, max_angle=np.pi):
    phi = rng.normal(size=(n, 3))
    return phi * (rng.uniform(0, max_angle, n) / np.linalg.norm(phi, axis=1))[:, None]


def test_exp_and_log_against_scipy(rng):
    phi = random_vectors(rng, 2000, np.pi * (1 - 1e-6))
    R = so3.exp(phi)
    np.testing.assert_allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(so3.log(R), Rotation.from_matrix(R).as_rotvec(), atol=1e-9)
    for phi0 in ([0.0, 0.0, 0.0], [1e-9, -2e-9, 0.0], [np.pi - 1e-7, 0.0, 0.0], [0.0, 0.0, np.pi - 1e-5]):
        np.testing.assert_allclose(so3.log(so3.exp(np.array(phi0))), phi0, atol=1e-8)


def test_the_left_jacobian_maps_rotation_vector_rates_to_angular_velocity(rng):
    """Exp(φ + ε e_k) Exp(φ)ᵀ ≈ Exp(ε J_l(φ) e_k): by central differences, and J_l⁻¹ its inverse."""
    phi = random_vectors(rng, 50, 3.0)
    J, Jinv = so3.left_jacobian(phi), so3.left_jacobian_inverse(phi)
    np.testing.assert_allclose(J @ Jinv, np.broadcast_to(np.eye(3), J.shape), atol=1e-12)
    eps = 1e-6
    for k in range(3):
        e = eps * np.eye(3)[k]
        fd = (so3.log(so3.exp(phi + e) @ np.swapaxes(so3.exp(phi), 1, 2))
              - so3.log(so3.exp(phi - e) @ np.swapaxes(so3.exp(phi), 1, 2))) / (2 * eps)
        np.testing.assert_allclose(fd, J[:, :, k], atol=1e-8)


@pytest.fixture(params=NAMES)
def robot(request, tmp_path):
    if request.param == "hoap2":
        return Robot.hoap2()
    path, joints, hands = urdfs.write(request.param, tmp_path)
    return Robot.from_urdf(path, joints=joints, hands=hands)


def test_hand_frames_of_every_evaluator_equal_pinocchio(robot, rng):
    thetas = rng.uniform(robot.lower, robot.upper, (6, robot.n_joints))
    bx, bR, bJ, bJw = robot.hand_poses(thetas, jacobian=True)  # the tree's numpy evaluator
    for i, th in enumerate(thetas):
        x, R, J, Jw = robot.hand_poses(th, jacobian=True)  # pinocchio
        np.testing.assert_allclose(bx[i], x, atol=1e-12)
        np.testing.assert_allclose(bR[i], R, atol=1e-12)
        np.testing.assert_allclose(bJ[i], J, atol=1e-12)
        np.testing.assert_allclose(bJw[i], Jw, atol=1e-12)
        # the angular rows by finite differences of the rotations: dR Rᵀ = [ω]ₓ dt
        eps = 1e-6
        for c in range(robot.n_joints):
            d = np.zeros(robot.n_joints)
            d[c] = eps
            Rp, Rm = robot.hand_poses(th + d)[1], robot.hand_poses(th - d)[1]
            w = so3.log(Rp @ np.swapaxes(Rm, 1, 2)) / (2 * eps)
            np.testing.assert_allclose(w.reshape(-1), Jw[:, c], atol=1e-7)

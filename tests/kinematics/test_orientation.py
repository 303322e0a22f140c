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


# ---------------------------------------------------------------- hands held in orientation: x = [p, L Log(R_refᵀR)]

@pytest.fixture(params=NAMES + ["panda"])
def held(request, tmp_path):
    """Each robot with every hand held in orientation (listed in reverse order: x keeps the hands' order)."""
    if request.param == "hoap2":
        base = Robot.hoap2()
        return Robot.from_urdf(base.urdf_path, rest=base.rest, orientation=base.hand_names[::-1], orientation_length=0.25)
    if request.param == "panda":
        pytest.importorskip("cmeel", reason="example-robot-data is not installed")
        return Robot.from_urdf("package://example-robot-data/robots/panda_description/urdf/panda.urdf",
                               joints=[f"panda_joint{i}" for i in range(1, 8)], hands=["panda_hand_tcp"],
                               rest=[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], orientation=["panda_hand_tcp"])
    path, joints, hands = urdfs.write(request.param, tmp_path)
    return Robot.from_urdf(path, joints=joints, hands=hands, orientation=hands[::-1])


def test_orientation_coordinates_are_scaled_rotation_vectors_from_the_rest(held, rng):
    """x = (positions, L·rotvec(R_refᵀR) per hand) with R_ref the hand at rest, by scipy on pinocchio's
    frame rotations; x_φ = 0 at rest; orientations(x) gives the rotations back."""
    assert held.orientation == held.hand_names and held.n_x == 6 * held.n_hands
    nh3, L = 3 * held.n_hands, held.orientation_length
    _, R_rest, _, _ = held.hand_poses(held.rest)
    np.testing.assert_allclose(held.hands(held.rest)[nh3:], 0.0, atol=1e-12)
    for th in rng.uniform(held.lower, held.upper, (5, held.n_joints)):
        x = held.hands(th)
        p, R, _, _ = held.hand_poses(th)
        np.testing.assert_allclose(x[:nh3], p, atol=1e-14)
        rel = Rotation.from_matrix(np.swapaxes(R_rest, 1, 2) @ R).as_rotvec()
        np.testing.assert_allclose(x[nh3:], L * rel.reshape(-1), atol=1e-9)
        np.testing.assert_allclose(held.orientations(x), R, atol=1e-9)


def test_orientation_rows_of_every_evaluator_agree_and_are_the_derivative(held, rng):
    """pinocchio (one θ), the numpy batch, the compiled evaluator and casadi give the same x and J
    (1e-11), and J is the central finite difference of pinocchio's x (1e-6)."""
    from pbdqp.kinematics.compiled import hand_kinematics
    from pbdqp.kinematics.symbolic import casadi_kinematics
    fk = casadi_kinematics(held)
    nt = len(held.tree.parent)
    work = (np.empty((nt, 3, 3)), np.empty((nt, 3)), np.empty(held.n_x), np.empty((held.n_x, held.n_joints)),
            np.empty((3, 3)), np.empty((3, 3)))
    thetas = rng.uniform(held.lower, held.upper, (5, held.n_joints))
    bx, bJ = held.hands_and_jacobian(thetas)
    for i, th in enumerate(thetas):
        x, J = held.hands_and_jacobian(th)
        hand_kinematics(th, *held.tree.arrays(), *work)
        cx, cJ = (np.array(v) for v in fk(th))
        for other_x, other_J in ((bx[i], bJ[i]), (work[2], work[3]), (cx.ravel(), cJ)):
            np.testing.assert_allclose(other_x, x, atol=1e-11)
            np.testing.assert_allclose(other_J, J, atol=1e-11)
        eps = 1e-6
        fd = np.column_stack([(held.hands(th + eps * e) - held.hands(th - eps * e)) / (2 * eps) for e in np.eye(held.n_joints)])
        np.testing.assert_allclose(J, fd, atol=1e-6)


def test_compiled_log_and_inverse_jacobian_equal_the_numpy_ones(rng):
    from pbdqp.kinematics import compiled
    out = np.empty((3, 3))
    for phi in list(random_vectors(rng, 200)) + [np.zeros(3), np.array([1e-9, 0, 0]), np.array([0, np.pi - 1e-6, 0]),
                                                 np.array([0.0, 0.0, -(np.pi - 1e-5)])]:
        R = so3.exp(phi)
        np.testing.assert_allclose(compiled.log(R), so3.log(R), atol=1e-12)
        if np.linalg.norm(phi) < 3.0:
            compiled.left_jacobian_inverse(*phi, out)
            np.testing.assert_allclose(out, so3.left_jacobian_inverse(phi), atol=1e-12)
    # the compiled orientation coordinates (one configuration, m hands) = the numpy formula
    R, ref, Jw = so3.exp(random_vectors(rng, 3, 2.0)), so3.exp(random_vectors(rng, 3, 3.0)), rng.normal(size=(3, 3, 5))
    x, J = np.empty(9), np.empty((9, 5))
    compiled.coordinates(R, Jw, ref, 0.3, x, J)
    x_np, J_np = so3.coordinates(R, ref, 0.3, Jw)
    np.testing.assert_allclose(x, x_np, atol=1e-12)
    np.testing.assert_allclose(J, J_np, atol=1e-12)


def test_orientation_is_checked_and_recorded(tmp_path):
    path, joints, hands = urdfs.write(list(urdfs.ROBOTS)[0], tmp_path)
    with pytest.raises(ValueError, match="orientation must name hands"):
        Robot.from_urdf(path, joints=joints, hands=hands, orientation=["no_such_hand"])
    for bad in (-1.0, 0.0, float("nan"), "long"):
        with pytest.raises(ValueError, match="orientation_length"):
            Robot.from_urdf(path, joints=joints, hands=hands, orientation=hands, orientation_length=bad)
    plain = Robot.from_urdf(path, joints=joints, hands=hands)
    turned = Robot.from_urdf(path, joints=joints, hands=hands, orientation=hands)
    assert "orientation" not in plain.identity()  # position-only records stay the paper's
    assert any("orientation" in d for d in plain.differences(turned.identity()))
    other_rest = Robot.from_urdf(path, joints=joints, hands=hands, orientation=hands,
                                 rest=np.clip(turned.rest + 0.2, turned.lower, turned.upper))
    assert any("reference orientations" in d for d in other_rest.differences(turned.identity()))
    assert turned.differences(turned.identity()) == []

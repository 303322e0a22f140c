"""The batched rollout equals per-context reproductions (with and without active limits)."""

import numpy as np
import pytest

from pbdqp import learn, reproduce
from pbdqp.qp import JointLimits
from pbdqp.batch import batched_cholesky_solve, reproduce_batch
from pbdqp.tasks import grasp_points, load


@pytest.fixture(scope="module")
def bucket():
    task = load("bucket")
    return task, learn(task.demos)


def contexts(task, robot, n, rng):
    centre = np.array(task.scene["object"]["position"])
    positions = centre + rng.uniform(-1, 1, (n, 3)) * [0.04, 0.04, 0.0]
    return np.array([grasp_points(task.scene, p, robot) for p in positions])


def test_batched_cholesky_solve(rng):
    A = rng.normal(size=(50, 6, 6))
    P = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(6)
    b = rng.normal(size=(50, 6))
    np.testing.assert_allclose(batched_cholesky_solve(P, b), np.linalg.solve(P, b[:, :, None])[:, :, 0], rtol=1e-10)
    with pytest.raises(np.linalg.LinAlgError):
        batched_cholesky_solve(-P, b)


@pytest.mark.parametrize("space", ["latent", "joint"])
def test_batch_equals_per_context(bucket, hoap2, rng, space):
    task, skill = bucket
    O = contexts(task, hoap2, 12, rng)
    batch = reproduce_batch(skill, hoap2, O, space=space)
    assert batch.theta.shape == (12, 100, 9) and batch.H.shape == (12, 100)
    for b, o in enumerate(O):
        one = reproduce(skill, hoap2, o, space=space, engine="python")  # pinocchio, step by step
        np.testing.assert_allclose(batch.theta[b], one.theta, atol=1e-9)
        np.testing.assert_allclose(batch.x[b], one.x, atol=1e-9)
        np.testing.assert_allclose(batch.H[b], one.H, rtol=1e-7, atol=1e-9)
    np.testing.assert_array_equal(batch.h, one.h)


@pytest.mark.parametrize("space", ["latent", "joint"])
def test_batch_with_active_limits_equals_per_context_qp(bucket, hoap2, rng, space):
    task, skill = bucket
    O = contexts(task, hoap2, 8, rng)
    free = reproduce_batch(skill, hoap2, O, space=space)
    lower, upper = hoap2.lower.copy(), hoap2.upper.copy()
    j = int(np.argmax(free.theta.max(axis=(0, 1)) - free.theta.min(axis=(0, 1))))  # the most used joint
    upper[j] = np.percentile(free.theta[:, :, j], 70)
    limits = [JointLimits(lower=lower, upper=upper)]
    batch = reproduce_batch(skill, hoap2, O, solver="daqp", space=space, constraints=limits)
    assert batch.n_constrained.sum() > 0
    assert np.all(batch.theta[:, :, j] <= upper[j] + 1e-7)
    for b, o in enumerate(O):
        one = reproduce(skill, hoap2, o, solver="daqp", space=space, constraints=limits)
        np.testing.assert_allclose(batch.theta[b], one.theta, atol=1e-6)


def test_batch_bad_shapes(bucket, hoap2):
    task, skill = bucket
    with pytest.raises(ValueError, match="object_positions must be"):
        reproduce_batch(skill, hoap2, np.zeros((4, 5)))
    with pytest.raises(ValueError, match="analytic solver handles no constraints"):
        reproduce_batch(skill, hoap2, np.zeros((4, 3)), constraints=[JointLimits()])


@pytest.mark.parametrize("space", ["latent", "joint"])
def test_numba_engine_equals_numpy_engine(bucket, hoap2, rng, space):
    task, skill = bucket
    O = contexts(task, hoap2, 40, rng)
    a = reproduce_batch(skill, hoap2, O, space=space, engine="numba")
    b = reproduce_batch(skill, hoap2, O, space=space, engine="numpy")
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-9)
    np.testing.assert_allclose(a.H, b.H, rtol=1e-7, atol=1e-9)
    with pytest.raises(ValueError, match="unconstrained rollouts only"):
        reproduce_batch(skill, hoap2, O, solver="daqp", constraints=[JointLimits()], engine="numba")
    with pytest.raises(ValueError, match="engine must be"):
        reproduce_batch(skill, hoap2, O, engine="cuda")


def test_kernel_kinematics_of_a_general_chain(tmp_path, rng):
    from pbdqp import Robot, kernels
    from test_robot import GENERIC

    path = tmp_path / "generic.urdf"
    path.write_text(GENERIC)
    robot = Robot.from_urdf(path, joints=["c", "a", "b"], hands=("tip", "l2"))
    arrays = kernels.chain_arrays(robot.chain)
    nj = len(arrays[0])
    buffers = [np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty(6), np.empty((6, 3)), np.empty((3, 3)), np.empty((3, 3))]
    for theta in rng.uniform(robot.lower, robot.upper, size=(20, 3)):
        kernels._kinematics(theta, *arrays, *buffers)
        x, J = robot.hands_and_jacobian(theta)
        np.testing.assert_allclose(buffers[2], x, atol=1e-13)
        np.testing.assert_allclose(buffers[3], J, atol=1e-13)


@pytest.mark.parametrize("space", ["latent", "joint"])
def test_reproduce_kernel_equals_python_steps(bucket, hoap2, rng, space):
    task, skill = bucket
    for o in contexts(task, hoap2, 5, rng):
        fast = reproduce(skill, hoap2, o, space=space)
        assert fast.stats.get("engine") == "numba"
        slow = reproduce(skill, hoap2, o, space=space, engine="python")
        np.testing.assert_allclose(fast.theta, slow.theta, atol=1e-9)
        np.testing.assert_allclose(fast.x, slow.x, atol=1e-9)
        np.testing.assert_allclose(fast.H, slow.H, rtol=1e-7, atol=1e-9)

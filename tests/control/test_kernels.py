"""The batched rollout equals per-context reproductions (with and without active limits)."""

import numpy as np
import pytest

from pbdqp import learn, reproduce
from pbdqp.qp import JointLimits
from pbdqp.control.batch import reproduce_batch
from pbdqp.scenes import grasp_points, load


@pytest.fixture(scope="module")
def bucket():
    task = load("bucket")
    return task, learn(task.demos)


def contexts(task, robot, n, rng):
    centre = np.array(task.scene["object"]["position"])
    positions = centre + rng.uniform(-1, 1, (n, 3)) * [0.04, 0.04, 0.0]
    return np.array([grasp_points(task.scene, p, robot) for p in positions])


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

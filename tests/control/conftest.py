import numpy as np
import pytest

from pbdqp.scenes import grasp_points
from learned import learned


@pytest.fixture(scope="module")
def bucket():
    return learned("bucket")


def contexts(task, robot, n, rng):
    """n object points drawn inside ±4 cm of the scene's object, as grasp points (n, 3 n_hands)."""
    centre = np.array(task.scene["object"]["position"])
    positions = centre + rng.uniform(-1, 1, (n, 3)) * [0.04, 0.04, 0.0]
    return np.array([grasp_points(task.scene, p, robot) for p in positions])


@pytest.fixture
def draw_contexts():
    return contexts

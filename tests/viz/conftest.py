import pytest

from pbdqp import reproduce
from pbdqp.scenes import grasp_points
from learned import learned


@pytest.fixture(scope="module")
def chess(hoap2):
    task, skill = learned("chess")
    rep = reproduce(skill, hoap2, grasp_points(task.scene, task.scene["object"]["position"], hoap2), space="joint")
    return task, skill, rep

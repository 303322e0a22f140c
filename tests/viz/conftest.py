import pytest

from pbdqp import learn, reproduce
from pbdqp.scenes import grasp_points, load


@pytest.fixture(scope="module")
def chess(hoap2):
    task = load("chess")
    skill = learn(task.demos)
    rep = reproduce(skill, hoap2, grasp_points(task.scene, task.scene["object"]["position"], hoap2), space="joint")
    return task, skill, rep

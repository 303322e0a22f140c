"""Tasks of one's own added to the controller's, not replacing them (``extra_tasks=``), in
reproduce and the Controller; ``tasks=`` says what it drops."""

import warnings

import numpy as np
import pytest

from learned import learned
from pbdqp import Controller, reproduce
from pbdqp.qp import Task, imitation_tasks


class HoldJoint(Task):
    """w (θ̇_0)²: keep joint 0 still, weight w in rad⁻² (per step)."""

    name = "hold_joint0"

    def __init__(self, w):
        self.w = w

    def residual(self, state):
        M = state.S[:1].copy()
        return M, np.zeros(1), np.array([[self.w]])


def test_an_extra_task_adds_to_the_defaults_and_keeps_the_damping():
    task, skill = learned("chess")
    robot, o = task.robot, task.demos.objects[0]
    base = reproduce(skill, robot, o)
    zero = reproduce(skill, robot, o, extra_tasks=[HoldJoint(0.0)])  # a task of no weight: the defaults' step
    np.testing.assert_allclose(zero.theta, base.theta, atol=1e-9)
    held = reproduce(skill, robot, o, extra_tasks=[HoldJoint(1e6)])
    assert np.abs(np.diff(held.theta[:, 0])).max() < 0.05 * np.abs(np.diff(base.theta[:, 0])).max()
    with pytest.warns(UserWarning, match=r"tasks= replaces the controller's own tasks.*DampingTask\(10000\).*extra_tasks="):
        replaced = reproduce(skill, robot, o, tasks=imitation_tasks())
    assert np.abs(replaced.theta - base.theta).max() > 1e-3  # the damping dropped: another motion


def test_the_controller_takes_extra_tasks_too():
    task, skill = learned("chess")
    robot, o = task.robot, task.demos.objects[0]
    one = reproduce(skill, robot, o, extra_tasks=[HoldJoint(1e6)])
    controller = Controller(skill, robot, extra_tasks=[HoldJoint(1e6)])
    assert controller.engine == "python"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theta = [controller.reset(o)]
        while not controller.done:
            theta.append(controller.step(theta[-1]))
    np.testing.assert_allclose(np.array(theta), one.theta, atol=1e-9)

"""Tasks of one's own added to the controller's, not replacing them (``extra_tasks=``), in
reproduce and the Controller; ``tasks=`` says what it drops."""

import warnings

import numpy as np
import pytest

from learned import learned
from pbdqp import Controller, DivergenceWarning, reproduce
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


def test_shape_mistakes_name_the_argument_or_the_task():
    """A start posture or a task of the wrong shape: the message names theta0 (or the task), the
    expected and the given shapes, in reproduce, reproduce_batch and the Controller alike."""
    from pbdqp import reproduce_batch

    task, skill = learned("chess")
    robot, o = task.robot, task.demos.objects[0]
    for call in (lambda: reproduce(skill, robot, o, theta0=np.zeros(3)),
                 lambda: reproduce_batch(skill, robot, o[None], theta0=np.zeros(3)),
                 lambda: Controller(skill, robot).reset(o, theta0=np.zeros(3))):
        with pytest.raises(ValueError, match=r"theta0 must have shape \(9,\), one angle per joint .*got \(3,\)"):
            call()

    class Wrong(HoldJoint):
        name = "mine"

        def residual(self, state):
            return np.zeros((2, 3)), np.zeros(2), np.eye(2)

    with pytest.raises(ValueError, match=r"task 'mine' \(Wrong\): residual\(state\) must return M \(k, 9\).*got M \(2, 3\)"):
        reproduce(skill, robot, o, extra_tasks=[Wrong(1.0)])


def test_a_step_built_by_hand_is_the_controllers_own():
    """Controller.step_problem: the StepState and qpsolvers.Problem of the next step; solved by hand
    with daqp it gives the controller's own daqp step (1e-12) at every step of a chess reproduction,
    and the default compiled step to 1e-8 (another solver on the same problem)."""
    import qpsolvers

    task, skill = learned("chess")
    robot, o = task.robot, task.demos.objects[0]
    own = Controller(skill, robot, solver="daqp", engine="python")
    default = Controller(skill, robot)
    assert default.engine == "numba"
    theta = own.reset(o)
    default.reset(o)
    while not own.done:
        state, problem = own.step_problem(theta)
        assert state.j == round(own.j) + 1 and problem.G is not None and problem.constraint_rows
        u = qpsolvers.solve_problem(problem, "daqp").x
        by_hand = state.theta + state.S @ u
        compiled = default.step(theta)
        theta = own.step(theta)
        np.testing.assert_allclose(by_hand, theta, atol=1e-12)
        np.testing.assert_allclose(compiled, theta, atol=1e-8)
    with pytest.raises(ValueError, match="the skill is done"):
        own.step_problem(theta)


@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
def test_the_batch_takes_extra_tasks_context_by_context_and_says_so():
    from pbdqp import reproduce_batch

    task, skill = learned("chess")
    robot = task.robot
    O = task.demos.objects[:2]
    with pytest.warns(UserWarning, match="extra_tasks: the contexts run one after the other on the Python step"):
        batch = reproduce_batch(skill, robot, O, extra_tasks=[HoldJoint(1e6)])
    for b in range(2):
        one = reproduce(skill, robot, O[b], extra_tasks=[HoldJoint(1e6)])
        n = len(one.theta)  # the batch pads a context that ended early with its last posture
        np.testing.assert_allclose(batch.theta[b, :n], one.theta, atol=1e-12)
        np.testing.assert_allclose(batch.theta[b, n:], np.broadcast_to(one.theta[-1], batch.theta[b, n:].shape), atol=1e-12)
        np.testing.assert_allclose(batch.H[b, : len(one.H)], one.H, rtol=1e-9, atol=1e-12)
        assert batch.reached[b] == one.reached
    with pytest.raises(ValueError, match="the numba engine holds eq. 13's tasks and extra frame tasks"):
        reproduce_batch(skill, robot, O, extra_tasks=[HoldJoint(1.0)], engine="numba")


@pytest.mark.parametrize("space", ["joint", "latent"])
def test_extra_tasks_of_constant_form_run_compiled_and_equal_the_python_step(space):
    """A posture task, a joint coupling with a velocity damping, a frame task (a pose, with the
    Levenberg–Marquardt term), a position task with a posture task and the left hand held in the right
    hand's frame (a relative pose), added to the learned skill: the
    compiled rollout (reproduce, reproduce_batch, the Controller's tick) runs them and equals the
    Python step (daqp on the step's own QP) to 1e-9 rad; the motion is another than without them."""
    from pbdqp import reproduce_batch
    from pbdqp.qp import FrameTask, JointCouplingTask, PostureTask, RelativeFrameTask, VelocityDampingTask

    task, skill = learned("chess")
    robot = task.robot
    O = task.demos.objects[:2]
    base = reproduce(skill, robot, O[0], space=space, phase=False)
    pose = FrameTask("r_hand", position_cost=100.0, orientation_cost=10.0, lm_damping=1e-3)
    pose.set_target_from(robot, robot.rest)
    apart = RelativeFrameTask("l_hand", "r_hand", position_cost=30.0, orientation_cost=1.0)
    apart.set_target_from(robot, robot.rest)
    # the frame tasks pull the hands off the skill's motion: the phase then waits, and a wait's length
    # turns on thresholds that round-off can tip; their steps are compared on the clock
    for extra, paced in (([PostureTask(1.0, target=robot.rest)], True),
                         ([JointCouplingTask(["r_shoulder_pitch", "torso_pitch"], [1.0, -1.0], cost=3.0), VelocityDampingTask(2.0)], True),
                         ([pose], False),
                         ([FrameTask("l_hand", 10.0, target=robot.hands(robot.rest)[3:6]), PostureTask(0.5, target=robot.rest)], False),
                         ([apart], False)):
        fast = reproduce(skill, robot, O[0], space=space, extra_tasks=extra, phase=paced)
        slow = reproduce(skill, robot, O[0], space=space, extra_tasks=extra, engine="python", solver="daqp", phase=paced)
        assert fast.stats.get("engine") == "numba" and len(fast.theta) == len(slow.theta)
        np.testing.assert_allclose(fast.theta, slow.theta, atol=1e-9)
        assert np.abs(fast.theta[: len(base.theta)] - base.theta[: len(fast.theta)]).max() > 1e-3
        with warnings.catch_warnings():
            warnings.filterwarnings("error", message="extra_tasks", category=UserWarning)  # no "one after the other": compiled
            warnings.simplefilter("ignore", DivergenceWarning)  # expected: a hand pulled off its learned relation
            batch = reproduce_batch(skill, robot, O, space=space, extra_tasks=extra, phase=paced)
        np.testing.assert_allclose(batch.theta[0, : len(fast.theta)], fast.theta, atol=1e-12)
        controller = Controller(skill, robot, space=space, extra_tasks=extra, phase=paced)
        assert controller.engine == "numba"
        theta = [controller.reset(O[0])]
        while not controller.done:
            theta.append(controller.step(theta[-1]))
        np.testing.assert_allclose(np.array(theta), fast.theta, atol=1e-9)


def test_the_whole_horizon_takes_extra_tasks_too():
    """optimize_trajectory(extra_tasks=): a task of no weight gives the default plan (1e-9); holding
    joint 0 keeps it nearly still over the whole horizon, the plan's objective (H, damping and the
    task) no worse than its greedy start's, which is reproduce's with the same task; method='nlp'
    refuses it by name. (On the clock, phase=False: held still, joint 0 makes a paced skill wait.)"""
    from pbdqp import optimize_trajectory

    task, skill = learned("chess")
    robot, o = task.robot, task.demos.objects[0]
    base = optimize_trajectory(skill, robot, o, phase=False)
    zero = optimize_trajectory(skill, robot, o, extra_tasks=[HoldJoint(0.0)], phase=False)
    np.testing.assert_allclose(zero.theta, base.theta, atol=1e-9)
    held = optimize_trajectory(skill, robot, o, extra_tasks=[HoldJoint(1e6)], phase=False)
    assert np.abs(np.diff(held.theta[:, 0])).max() < 0.1 * np.abs(np.diff(base.theta[:, 0])).max()
    greedy = reproduce(skill, robot, o, solver="daqp", extra_tasks=[HoldJoint(1e6)], phase=False)
    cost = held.stats["objective_greedy"] - held.stats["H_greedy"]  # the damping and the task at the greedy start
    assert cost >= 1e6 * float((np.diff(greedy.theta[:, 0]) ** 2).sum())  # the task is in the objective
    assert held.stats["objective"] <= held.stats["objective_greedy"]
    with pytest.raises(ValueError, match="extra_tasks=.*needs method='qp'"):
        optimize_trajectory(skill, robot, o, method="nlp", extra_tasks=[HoldJoint(1.0)])

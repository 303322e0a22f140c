"""The field's task kinds and the skill-free step (pbdqp.qp.tasks, pbdqp.qp.task_step): each task's
Jacobian against finite differences of its own error on robots with unusual joints, hand-worked
small cases, and pink's solve_ik step for step (where pink is installed: the bench extra)."""

import numpy as np
import pinocchio as pin
import pytest

from pbdqp import Robot
from pbdqp.qp import (FrameTask, HalfSpace, JointCouplingTask, JointLimits, PostureTask, RelativeFrameTask, Solver,
                      StepProblem, Task, TaskQP, VelocityLimits, task_state, task_step)
from pbdqp.scenes.generator import ROBOTS
from urdfs import write


def finite_difference(task, robot, theta, h=1e-6):
    """∂e/∂θ of ``task``'s error by central differences, column by column."""
    cols = []
    for i in range(robot.n_joints):
        d = np.zeros(robot.n_joints)
        d[i] = h
        plus = task.error_and_jacobian(task_state(robot, theta + d, 0.01))[0]
        minus = task.error_and_jacobian(task_state(robot, theta - d, 0.01))[0]
        cols.append((plus - minus) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("name", ["negative_axes", "unaligned_rpy", "prismatic", "locked_joint", "two_hands"])
def test_a_frame_task_jacobian_is_the_derivative_of_its_error(name, tmp_path, rng):
    path, joints, hands = write(name, tmp_path)
    robot = Robot.from_urdf(path, joints=joints, hands=hands)
    theta = rng.uniform(0.3 * robot.lower, 0.3 * robot.upper)
    task = FrameTask(hands[0])
    task.set_target_from(robot, theta + rng.normal(0, 0.2, robot.n_joints))  # a pose away from θ's
    e, J = task.error_and_jacobian(task_state(robot, theta, 0.01))
    assert np.linalg.norm(e) > 1e-2
    np.testing.assert_allclose(J, finite_difference(task, robot, theta), atol=1e-6)
    point = FrameTask(hands[0], target=robot.hands(theta + 0.1)[:3])  # a position alone: a position task
    e, J = point.error_and_jacobian(task_state(robot, theta, 0.01))
    np.testing.assert_allclose(e, robot.hands(theta)[:3] - robot.hands(theta + 0.1)[:3], atol=1e-12)
    np.testing.assert_allclose(J, finite_difference(point, robot, theta), atol=1e-6)
    if len(hands) == 2:  # hand to hand
        rel = RelativeFrameTask(hands[0], hands[1])
        rel.set_target_from(robot, theta + rng.normal(0, 0.2, robot.n_joints))
        e, J = rel.error_and_jacobian(task_state(robot, theta, 0.01))
        assert np.linalg.norm(e) > 1e-2
        np.testing.assert_allclose(J, finite_difference(rel, robot, theta), atol=1e-6)


def test_a_frame_task_brings_its_frame_to_the_target_from_any_posture(hoap2):
    """Dead-beat frame task, no limits: the pose error halves at every step at least (Gauss–Newton)
    and ends below a micrometre; the posture task keeps the redundant directions bounded."""
    theta = hoap2.rest + 0.2
    target_theta = hoap2.rest - 0.15
    task = FrameTask("r_hand", position_cost=1.0, orientation_cost=0.0)
    task.set_target_from(hoap2, target_theta)
    errors = []
    for _ in range(8):
        errors.append(np.linalg.norm(task.error_and_jacobian(task_state(hoap2, theta, 0.01))[0][:3]))
        theta = task_step(hoap2, theta, [task, PostureTask(1e-6, target=hoap2.rest)], 0.01).theta
    final = hoap2.hands(theta)[:3]
    target = hoap2.hands(target_theta)[:3]
    assert np.linalg.norm(final - target) < 1e-6
    assert all(b < 0.5 * a for a, b in zip(errors[:4], errors[1:5]))


def test_cost_forms_scalar_vector_matrix_are_one_weight(hoap2):
    theta = hoap2.rest + 0.1
    state = task_state(hoap2, theta, 0.01)
    Ps = []
    for cost in (2.0, np.full(9, 2.0), 2.0 * np.eye(9)):
        task = PostureTask(cost, target=hoap2.rest)
        Ps.append(StepProblem([task]).cost(state))
    for P, q in Ps[1:]:
        np.testing.assert_allclose(P, Ps[0][0], rtol=0, atol=0)
        np.testing.assert_allclose(q, Ps[0][1], rtol=0, atol=0)
    np.testing.assert_allclose(Ps[0][0], 2 * 4.0 * np.eye(9))  # P = 2 MᵀWM, W = CᵀC = 4 I
    with pytest.raises(ValueError, match="PostureTask: a cost vector must have 9 entries"):
        StepProblem([PostureTask(np.ones(3), target=hoap2.rest)]).cost(state)
    with pytest.raises(ValueError, match="cost must be ≥ 0"):
        PostureTask(-1.0, target=hoap2.rest).residual(state)


def test_joint_coupling_by_hand(hoap2):
    """Coupling r_shoulder_pitch = l_shoulder_pitch (ratios 1, −1) alone, dead-beat: the least-norm
    step is Δθ = −e Aᵀ / (A Aᵀ) (closed form), the two joints meet half-way."""
    theta = hoap2.rest.copy()
    i, k = hoap2.joint_names.index("r_shoulder_pitch"), hoap2.joint_names.index("l_shoulder_pitch")
    theta[i], theta[k] = 0.4, -0.2
    task = JointCouplingTask(["r_shoulder_pitch", "l_shoulder_pitch"], [1.0, -1.0])
    step = task_step(hoap2, theta, [task], 0.01, damping=1e-10)
    expected = np.zeros(9)
    expected[i], expected[k] = -0.3, 0.3
    np.testing.assert_allclose(step.delta, expected, atol=1e-8)
    np.testing.assert_allclose(step.theta[i], step.theta[k], atol=1e-8)
    with pytest.raises(ValueError, match=r"\['nope'\] are not joints of θ"):
        task_step(hoap2, theta, [JointCouplingTask(["nope"], [1.0])], 0.01)


def test_a_barrier_takes_only_its_share_of_the_margin(hoap2):
    """A half-space barrier with gain γ: a frame task pulls the hand 5 cm through the plane; each
    step keeps (1 − γ) of the margin left (to first order: three steps, before the linearisation's
    error of the larger steps near the plane shows), the hard row (γ = 1) lets the first step reach
    the plane."""
    theta = hoap2.rest.copy()
    theta[1], theta[4] = 0.8, -1.0  # shoulder and elbow bent: away from the straight arm's singularity
    z0 = hoap2.hands(theta)[2]
    task = FrameTask("r_hand", 1.0, 0.0)
    task.set_target_from(hoap2, theta)
    task.target.translation = task.target.translation - [0, 0, 0.05]  # 5 cm down, the orientation kept
    plane = z0 - 0.01
    margins = []
    for gain in (0.5, 1.0):
        th = theta.copy()
        row = HalfSpace("r_hand", [0, 0, 1], plane, gain=gain)
        m = []
        for _ in range(3):
            th = task_step(hoap2, th, [task, PostureTask(1e-2, target=theta)], 0.01, constraints=[row]).theta
            m.append(hoap2.hands(th)[2] - plane)
        margins.append(m)
    barrier, hard = margins
    np.testing.assert_allclose(barrier[0], 0.5 * 0.01, atol=5e-4)  # half the 10 mm margin left after one step
    assert 0.3 < barrier[1] / barrier[0] < 0.7 and 0.3 < barrier[2] / barrier[1] < 0.7 and min(barrier[:3]) > 0
    assert abs(hard[0]) < 1e-3  # the hard row: on the plane in one step (to the linearisation's error)


def test_named_mistakes(hoap2):
    theta = hoap2.rest
    with pytest.raises(TypeError, match=r"tasks\[0\] is the class PostureTask, not an instance"):
        task_step(hoap2, theta, [PostureTask], 0.01)
    with pytest.raises(ValueError, match="has no frame 'r_hnad'"):
        task_step(hoap2, theta, [FrameTask("r_hnad", target=np.zeros(3))], 0.01)
    with pytest.raises(ValueError, match=r"FrameTask\('r_hand'\) has no target"):
        task_step(hoap2, theta, [FrameTask("r_hand")], 0.01)
    with pytest.raises(ValueError, match="theta must have 9 joint values"):
        task_step(hoap2, theta[:3], [PostureTask(target=theta)], 0.01)
    with pytest.raises(ValueError, match="dt must be a positive number"):
        task_step(hoap2, theta, [PostureTask(target=theta)], 0.0)
    with pytest.raises(ValueError, match="unknown or uninstalled solver 'dapq'"):
        task_step(hoap2, theta, [PostureTask(target=theta)], 0.01, solver="dapq")


def pink_arm(name):
    """(Robot, pinocchio model of exactly its joints (the others locked at their neutral), tool frame)."""
    spec = ROBOTS[name].robot
    robot = Robot.from_urdf(spec["urdf"], joints=spec["joints"], hands=spec["hands"], rest=spec["rest"])
    locked = [robot.model.getJointId(n) for n in robot.model.names[1:] if n not in robot.joint_names]
    model = pin.buildReducedModel(robot.model, locked, robot.configuration(robot.rest)) if locked else robot.model
    assert list(model.names[1:]) == robot.joint_names
    return robot, model, spec["hands"][0]


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_equal_to_pink_step_for_step(name):
    """pink's FrameTask + PostureTask with its ConfigurationLimit (gain 1) and VelocityLimit, daqp on
    both sides, a moving target over 200 steps: pbdqp's task_step equals solve_ik × dt to 1e-8 rad at
    every step, with the velocity limits active at some of them. Skipped where pink is not
    installed (it is in the bench extra, not in the test extra CI installs)."""
    pink = pytest.importorskip("pink")
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask as PinkFrame, PostureTask as PinkPosture

    robot, model, frame = pink_arm(name)
    rest, dt = np.array(robot.rest), 0.01
    theirs = [PinkFrame(frame, position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3, gain=0.8), PinkPosture(cost=1e-2)]
    theirs[1].set_target(rest)
    ours = [FrameTask(frame, 1.0, 0.5, gain=0.8, lm_damping=1e-3), PostureTask(1e-2, target=rest)]
    limits = [ConfigurationLimit(model, config_limit_gain=1.0), VelocityLimit(model)]
    configuration = pink.Configuration(model, model.createData(), rest)
    start = configuration.get_transform_frame_to_world(frame).copy()
    theta, solver, worst, limited = rest.copy(), Solver("daqp"), 0.0, 0
    for k in range(200):
        T = start.copy()
        T.translation = start.translation + np.array([0.1 * np.sin(0.05 * k), 0.15 * np.sin(0.03 * k), 0.1 * (k > 100)])
        T.rotation = start.rotation @ pin.exp3(np.array([0.3 * np.sin(0.02 * k), 0.0, 0.2]))
        theirs[0].set_target(T)
        ours[0].set_target(T)
        v = pink.solve_ik(configuration, theirs, dt, solver="daqp", limits=limits)
        configuration.update(pin.integrate(model, configuration.q, v * dt))
        step = task_step(robot, theta, ours, dt, solver=solver, constraints=[JointLimits(), VelocityLimits.from_robot(robot)])
        np.testing.assert_allclose(step.velocity, v, atol=1e-8 / dt)
        theta = step.theta
        worst = max(worst, float(np.abs(theta - configuration.q).max()))
        limited += any(a.startswith("VelocityLimits") for a in step.solution.active)
    assert worst < 1e-8
    assert limited > 0


class OwnHeight(Task):
    """A task of one's own: a frame's height brought to z (m) at weight 0.5, gain 0.5, from the state's
    frame kinematics (world rows of its linear Jacobian)."""

    name = "own height"

    def __init__(self, frame, z):
        self.frame, self.z = frame, z

    def residual(self, state):
        T, J = state.frame(self.frame)
        return (T.rotation @ J[:3])[2:], np.array([-0.5 * (T.translation[2] - self.z)]), np.array([[0.5]])


@pytest.mark.parametrize("name", ["negative_axes", "unaligned_rpy", "prismatic", "locked_joint", "two_hands"])
def test_the_compiled_task_qp_is_the_python_step(name, tmp_path, rng):
    """TaskQP's compiled step (frame kinematics, log₆ and Jlog₆, the box of joint and velocity limits,
    the dual active set) against task_step with daqp on the same tasks, over a rollout of 40 steps
    towards a moving target with the limits active: equal to 1e-9 rad at every step. A pose and a
    position target, a relative pose (two hands), a posture task, a joint coupling, a task of one's own
    (its residual in Python, its terms in the kernel) and the Tikhonov damping."""
    path, joints, hands = write(name, tmp_path)
    robot = Robot.from_urdf(path, joints=joints, hands=hands)
    theta = 0.5 * (robot.lower + robot.upper) + rng.uniform(-0.2, 0.2, robot.n_joints)
    pose = FrameTask(hands[0], 1.0, 0.3, gain=0.7, lm_damping=1e-2)
    pose.set_target_from(robot, theta + rng.normal(0, 0.3, robot.n_joints))
    tasks = [pose, PostureTask(1e-2, target=theta), JointCouplingTask(robot.joint_names[:2], [1.0, 0.5], cost=0.1)]
    if len(hands) == 2:
        tasks.append(FrameTask(hands[1], 2.0, target=robot.hands(theta)[3:6] + 0.02))  # a position
        apart = RelativeFrameTask(hands[0], hands[1], 0.5, 0.2)  # hand to hand
        apart.set_target_from(robot, theta + rng.normal(0, 0.2, robot.n_joints))
        tasks.append(apart)
    tasks.append(OwnHeight(hands[-1], robot.hands(theta)[-1] - 0.03))  # one's own: its residual in Python
    limits = [JointLimits(margin=0.01), VelocityLimits(0.8)]
    compiled = TaskQP(robot, tasks, 0.02, limits)
    assert compiled.engine == "numba" and compiled.python_tasks == [tasks[-1]]
    solver, a, b, limited = Solver("daqp"), theta.copy(), theta.copy(), 0
    start = pose.target.copy()
    for k in range(40):
        moved = start.copy()
        moved.translation = start.translation + 0.05 * np.array([np.sin(0.2 * k), np.cos(0.3 * k), 0.0])
        pose.set_target(moved)
        fast = compiled.step(a)
        slow = task_step(robot, b, tasks, 0.02, solver=solver, constraints=limits)
        np.testing.assert_allclose(fast.theta, slow.theta, atol=1e-9)
        np.testing.assert_array_equal(compiled.posture(a), fast.theta)  # the same step, its posture alone
        np.testing.assert_allclose(compiled.solve(a), fast.velocity, rtol=0, atol=1e-12)
        a, b = fast.theta, slow.theta
        limited += bool(slow.solution.active)
        assert fast.solution.active == slow.solution.active
    assert limited > 0


def test_task_qp_falls_back_to_the_python_step_and_names_mistakes(hoap2):
    class Own(Task):
        name = "own"

        def residual(self, state):
            return np.eye(state.n_u), np.zeros(state.n_u), np.eye(state.n_u)

    own = TaskQP(hoap2, [Own()], 0.04)  # a task of one's own: compiled, its residual evaluated in Python
    assert own.engine == "numba" and len(own.python_tasks) == 1
    np.testing.assert_allclose(own.posture(hoap2.rest), hoap2.rest, atol=1e-12)  # M = I, c = 0: no motion

    class Wrong(Own):
        def residual(self, state):
            return np.eye(3), np.zeros(3), np.eye(3)

    with pytest.raises(ValueError, match=r"task 'own' \(Wrong\): residual\(state\) must return M \(k, 9\)"):
        TaskQP(hoap2, [Wrong()], 0.04).posture(hoap2.rest)
    assert TaskQP(hoap2, [PostureTask(target=hoap2.rest)], 0.04, [HalfSpace("r_hand", [0, 0, 1], -1.0)]).engine == "python"
    assert TaskQP(hoap2, [PostureTask(target=hoap2.rest)], 0.04, solver="daqp").engine == "python"
    qp = TaskQP(hoap2, [FrameTask("r_hand")], 0.04, [JointLimits()])
    assert qp.engine == "numba"
    with pytest.raises(ValueError, match=r"FrameTask\('r_hand'\) has no target"):
        qp.solve(hoap2.rest)
    qp.tasks[0].set_target(hoap2.hands(hoap2.rest)[:3])
    bad = hoap2.rest.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError, match="theta"):
        qp.solve(bad)
    with pytest.raises(ValueError, match="theta must have 9 joint values"):
        qp.solve(hoap2.rest[:4])
    with pytest.raises(TypeError, match=r"tasks\[0\] is the class FrameTask"):
        TaskQP(hoap2, [FrameTask], 0.04)


def test_a_distance_barrier_slows_the_arm_near_an_obstacle():
    """Collisions(gain=γ): a frame task pulls the Panda's hand 10 cm down towards a table-top box
    whose top is 4 cm below it, at half the URDF's speeds; the hard rows (γ = 1) let the arm close
    the gap to the margin and allowance (11 mm) in two steps, the barrier takes a share of what is
    left each step: the distance shrinks step by step, the margin is never crossed, and the
    barrier's first step keeps more of it than the hard rows'."""
    from pbdqp.geometry import Box
    from pbdqp.qp import Collisions

    robot, _, frame = pink_arm("panda")
    theta = np.array(robot.rest)
    hand = FrameTask(frame, 1.0, 0.0)
    hand.set_target_from(robot, theta)
    below = hand.target.translation[2]
    hand.target.translation = hand.target.translation - [0, 0, 0.10]
    table = Box([hand.target.translation[0], hand.target.translation[1], below - 0.04 - 0.05], [0.3, 0.3, 0.1])
    gaps = {}
    for gain in (1.0, 0.3):
        wall = Collisions(robot, [table], margin=0.01, gain=gain)
        assert (wall.distance_model(robot) is None) == (gain < 1)
        th, g = theta.copy(), []
        for _ in range(12):
            th = task_step(robot, th, [hand, PostureTask(1e-3, target=theta)], 0.01,
                           constraints=[wall, JointLimits(), VelocityLimits.from_robot(robot, 0.5)]).theta
            g.append(float(wall.clearances(th[None]).min()))
        gaps[gain] = np.array(g)
    assert gaps[0.3].min() >= 0.01 - 1e-3 and gaps[1.0].min() >= 0.01 - 1e-3
    assert gaps[0.3][0] > gaps[1.0][0] + 1e-3
    above = gaps[0.3] - 0.011
    assert np.all(np.diff(gaps[0.3]) <= 1e-9) and above[-1] < 0.1 * above[0]
    assert abs(gaps[1.0][1] - 0.011) < 5e-4


def test_task_qp_reads_changed_targets_and_costs(hoap2):
    """A posture target or cost set anew between two compiled steps is the next step's (the compiled
    step equals task_step after each change); a task's arrays are read-only copies, so an in-place
    change is an error, not a change the compiled step would miss; the array given stays writeable."""
    given = hoap2.rest + 0.1
    posture = PostureTask(1.0, target=given)
    assert given.flags.writeable and not posture.target.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        posture.target[0] = 1.0
    qp = TaskQP(hoap2, [posture], 0.04, [JointLimits()])
    assert qp.engine == "numba"
    theta = hoap2.rest.copy()
    for change in (lambda: None, lambda: posture.set_target(hoap2.rest - 0.1), lambda: setattr(posture, "cost", 5.0),
                   lambda: setattr(posture, "gain", 0.3)):
        change()
        fast = qp.step(theta).theta
        slow = task_step(hoap2, theta, [posture], 0.04, constraints=[JointLimits()]).theta
        np.testing.assert_allclose(fast, slow, atol=1e-10)


def test_a_posture_beyond_a_limit_by_more_than_a_step_is_named(hoap2):
    """From a posture 0.3 rad above a joint's upper limit with speeds of 1 rad/s over 0.04 s steps no
    step gets back within the limits: task_step and TaskQP (compiled and Python) name the joint and
    the amount; 0.02 rad above, one step brings it back."""
    theta = hoap2.rest.copy()
    k = 1
    theta[k] = hoap2.upper[k] + 0.3
    limits = [JointLimits(), VelocityLimits(1.0)]
    said = rf"theta lies outside the joint limits: joint '{hoap2.joint_names[k]}' at [-0-9.]+ rad is 0\.3000 rad above its upper limit"
    task = PostureTask(target=hoap2.rest)
    with pytest.raises(Exception, match=said):
        task_step(hoap2, theta, [task], 0.04, constraints=limits)
    for solver in ("auto", "daqp"):
        with pytest.raises(Exception, match=said):
            TaskQP(hoap2, [task], 0.04, limits, solver=solver).step(theta)
    theta[k] = hoap2.upper[k] + 0.02
    assert TaskQP(hoap2, [task], 0.04, limits).step(theta).theta[k] <= hoap2.upper[k] + 1e-9

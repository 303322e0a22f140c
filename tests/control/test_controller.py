"""The step controller as a feedback law: reproduce is it fed its own commands; it corrects pushes
that an open-loop replay does not, and follows an object that moves while it reaches."""

import numpy as np
import pytest

from pbdqp import Controller, reproduce
from pbdqp.control.reproduction import Reproduction
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points
from pbdqp.scenes.evaluate import outcome
from learned import learned


@pytest.fixture(scope="module")
def chess(hoap2):
    task, skill = learned("chess")
    return task, skill, grasp_points(task.scene, task.scene["object"]["position"], hoap2)


def as_reproduction(skill, robot, theta, o):
    x = robot.hands(theta)
    return Reproduction(skill.t.copy(), theta, x, x - o, skill.hand_commands(), skill.hands(), np.zeros(len(theta)),
                        o, "controller", "joint", {})


def push(robot, theta, hand, displacement):
    """Joint displacement that moves ``hand`` by ``displacement`` (3,) metres (least-norm, iterated)."""
    target = robot.hands(theta)[3 * hand: 3 * hand + 3] + displacement
    th = theta.copy()
    for _ in range(20):
        x, J = robot.hands_and_jacobian(th)
        Jh = J[3 * hand: 3 * hand + 3]
        th = th + np.linalg.lstsq(Jh, target - x[3 * hand: 3 * hand + 3], rcond=None)[0]
    return th - theta


@pytest.mark.parametrize("kw", [dict(), dict(solver="daqp", space="joint", constraints="limits")])
def test_fed_its_own_commands_it_is_reproduce(chess, hoap2, kw):
    """The Python step: reproduce(engine="python") is the Controller fed its own commands, bit for bit."""
    task, skill, o = chess
    kw = dict(kw)
    if kw.get("constraints") == "limits":
        kw["constraints"] = [JointLimits(hoap2)]
    python = reproduce(skill, hoap2, o, engine="python", **kw)
    controller = Controller(skill, hoap2, engine="python", **kw)
    assert controller.engine == "python"
    theta = [controller.reset(o)]
    while not controller.done:
        theta.append(controller.step(theta[-1]))
    np.testing.assert_array_equal(np.array(theta), python.theta)  # one code path
    np.testing.assert_allclose(controller.stats()["H"], python.H[:-1], rtol=1e-9, atol=1e-12)
    compiled = reproduce(skill, hoap2, o, **kw)
    np.testing.assert_allclose(np.array(theta), compiled.theta, atol=1e-9)


@pytest.mark.parametrize("space, limits", [("latent", False), ("joint", False), ("joint", True)])
def test_compiled_tick_is_the_compiled_rollout(chess, hoap2, space, limits):
    """The compiled tick runs the rollout kernel over one step: fed its own commands it gives
    reproduce's compiled trajectory to 1e-12 (and its H), and the Python step's to 1e-9."""
    task, skill, o = chess
    constraints = [JointLimits(hoap2)] if limits else []
    controller = Controller(skill, hoap2, space=space, constraints=constraints, limits=False)
    assert controller.engine == "numba"
    theta = [controller.reset(o)]
    while not controller.done:
        theta.append(controller.step(theta[-1]))
    compiled = reproduce(skill, hoap2, o, space=space, constraints=constraints, limits=False)
    assert compiled.stats["engine"] == "numba"
    np.testing.assert_allclose(np.array(theta), compiled.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(controller.stats()["H"], compiled.H[:-1], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(controller.stats()["n_active"], compiled.stats["n_active"])
    python = reproduce(skill, hoap2, o, space=space, constraints=constraints, engine="python",
                       solver="daqp" if limits else "analytic", limits=False)
    np.testing.assert_allclose(np.array(theta), python.theta, atol=1e-9)


def test_pushes_are_corrected_in_closed_loop_not_in_open_loop(chess, hoap2):
    task, skill, o = chess
    # on the clock (phase=False): the closed loop against the open-loop replay of the same T steps
    # (the paced closed loop, which also waits, is tests/control/test_phase.py's)
    plan = reproduce(skill, hoap2, o, space="joint", limits=False, phase=False)
    T = skill.T
    pushes = {T // 4: np.array([0.0, 0.03, 0.0]), T // 2: np.array([0.0, -0.05, 0.0])}  # 3 cm, then 5 cm sideways
    controller = Controller(skill, hoap2, space="joint", limits=False, phase=False)
    closed = [controller.reset(o)]
    open_loop = [plan.theta[0]]
    while not controller.done:
        j = len(closed)
        measured, replayed = closed[-1].copy(), open_loop[-1].copy()
        if j in pushes:  # someone moves the arm: the encoders say where it went
            measured = measured + push(hoap2, measured, 0, pushes[j])
            replayed = replayed + push(hoap2, replayed, 0, pushes[j])
        closed.append(controller.step(measured))
        open_loop.append(replayed + plan.theta[j] - plan.theta[j - 1])  # the plan's increments, replayed
    tol = task.scene["goal"]["tolerance"]
    good = outcome(as_reproduction(skill, hoap2, np.array(closed), o), task.scene, hoap2)
    bad = outcome(as_reproduction(skill, hoap2, np.array(open_loop), o), task.scene, hoap2)
    assert good["grasp_distance"]["r_hand"] <= tol and good["goal_distance"]["r_hand"] <= tol, good
    assert bad["grasp_distance"]["r_hand"] > tol or bad["goal_distance"]["r_hand"] > tol, bad


def test_an_object_that_slides_is_followed(chess, hoap2):
    task, skill, o = chess
    T = skill.T
    slide = np.tile([0.0, 0.02, 0.0], hoap2.n_hands)  # 2 cm between 10 % and 30 % of the motion

    def object_at(j):
        return o + slide * np.clip((j - 0.1 * T) / (0.2 * T), 0.0, 1.0)

    runs = {}
    for engine in ("auto", "python"):
        controller = Controller(skill, hoap2, space="joint", engine=engine, limits=False)
        theta = [controller.reset(o)]
        while not controller.done:
            j = len(theta)
            theta.append(controller.step(theta[-1], object_position=object_at(j)))
        runs[controller.engine] = np.array(theta)
    np.testing.assert_allclose(runs["numba"], runs["python"], atol=1e-9)  # ȯ enters both steps alike
    theta = runs["numba"]
    closes = int(np.flatnonzero(skill.hand_commands()[:, 0] > 0.5)[0])
    hand = hoap2.hands(theta[closes])[:3]
    assert np.linalg.norm(hand - object_at(closes)[:3]) <= 0.01
    still = reproduce(skill, hoap2, o, space="joint", limits=False)  # the plan made for where the piece was
    assert np.linalg.norm(still.x[closes, :3] - object_at(closes)[:3]) > np.linalg.norm(hand - object_at(closes)[:3])


def test_finer_ticks_interpolate_the_targets(chess, hoap2):
    task, skill, o = chess
    step = float(skill.t[1] - skill.t[0])
    whole = Controller(skill, hoap2, space="joint", limits=False)
    a = [whole.reset(o)]
    while not whole.done:
        a.append(whole.step(a[-1], dt=step))
    np.testing.assert_allclose(np.array(a), reproduce(skill, hoap2, o, space="joint", limits=False).theta, rtol=0, atol=1e-12)
    halves = {}
    for engine, dt in (("auto", step / 2), ("python", step / 2), ("auto", 0.3 * step)):
        half = Controller(skill, hoap2, space="joint", engine=engine, limits=False)
        b = [half.reset(o)]
        while not half.done:
            b.append(half.step(b[-1], dt=dt))
        assert half.j == skill.T - 1
        halves[half.engine, dt] = np.array(b)
    b = halves["numba", step / 2]
    assert len(b) == 2 * (skill.T - 1) + 1
    np.testing.assert_allclose(b, halves["python", step / 2], atol=1e-9)  # both interpolate alike
    xa, xb, xc = hoap2.hands(np.array(a)), hoap2.hands(b), hoap2.hands(halves["numba", 0.3 * step])
    assert np.abs(xb[::2] - xa).max() < 0.01  # the same motion, sampled twice as often
    assert np.linalg.norm(xc[-1] - xa[-1]) < 0.01  # ticks of 0.3 step end where whole steps do


def test_misuse_is_refused(chess, hoap2):
    task, skill, o = chess
    controller = Controller(skill, hoap2, limits=False)
    with pytest.raises(ValueError, match="call reset"):
        controller.step(np.zeros(9))
    theta = controller.reset(o)
    with pytest.raises(ValueError, match="9 values"):
        controller.step(np.zeros(8))
    with pytest.raises(ValueError, match="9 values"):
        controller.step(0.5)  # a scalar is not broadcast
    for engine in ("auto", "python"):
        other = Controller(skill, hoap2, engine=engine, limits=False)
        start = other.reset(o)
        with pytest.raises(ValueError, match="theta_measured.*(NaN|finite)"):
            other.step(np.where(np.arange(9) == 4, np.nan, start))
        assert other.j == 0.0
    with pytest.raises(ValueError, match="dt must be > 0"):
        controller.step(theta, dt=0.0)
    while not controller.done:
        theta = controller.step(theta)
    with pytest.raises(ValueError, match="the skill is done"):
        controller.step(theta)
    with pytest.raises(ValueError, match="without task frames"):
        controller.reset(o, frames={"goal": np.eye(4)})  # the paper's skill has no frames to pose
    with pytest.raises(TypeError, match="framez"):
        controller.reset(o, framez={})

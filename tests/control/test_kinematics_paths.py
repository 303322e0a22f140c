"""Every path that computes hand coordinates — demonstrations (x by FK), reproduce (compiled and Python
steps), reproduce_batch (both engines), optimize_trajectory — gives x = pinocchio's FK of its θ to
1e-10, on robots with negative and unaligned axes, prismatic and locked joints, and two hands; each
robot also with its last hand held in orientation (x then ends with that hand's L Log(R_refᵀR),
computed from pinocchio's frame rotation)."""

import numpy as np
import pytest

import urdfs
from learned import learn_once
from pbdqp import Controller, DemoSet, Robot, optimize_trajectory, reproduce, reproduce_batch
from pbdqp.qp import JointLimits


def pinocchio_hands(robot, thetas):
    return np.array([robot.hands(th) for th in np.asarray(thetas).reshape(-1, robot.n_joints)]).reshape(
        np.shape(thetas)[:-1] + (robot.n_x,))


def synthetic_demos(robot, rng, n=5, samples=200, T=30):
    """Smooth joint trajectories inside the limits around the middle of the range; a hand closes mid-way."""
    mid, span = (robot.lower + robot.upper) / 2, (robot.upper - robot.lower)
    recordings, objects = [], []
    for _ in range(n):
        t = np.linspace(0.0, 1.0, samples)
        amp = rng.uniform(0.05, 0.15, robot.n_joints) * span
        phase = rng.uniform(0, np.pi, robot.n_joints)
        theta = mid + amp * np.sin(np.pi * t[:, None] + phase) * t[:, None]
        h = np.zeros((samples, robot.n_hands))
        h[samples // 3: 2 * samples // 3] = 1.0
        recordings.append((t, theta, h))
        objects.append(robot.hands(theta[samples // 2])[:3 * robot.n_hands] + rng.normal(0, 0.005, 3 * robot.n_hands))
    return DemoSet.from_recordings(recordings, np.array(objects), robot, T=T)


@pytest.fixture(scope="module", params=[(name, held) for name in urdfs.ROBOTS for held in (False, True)],
                ids=lambda p: p[0] + ("-orientation" if p[1] else ""))
def case(request, tmp_path_factory):
    name, held = request.param
    path, joints, hands = urdfs.write(name, tmp_path_factory.mktemp("robots"))
    robot = Robot.from_urdf(path, joints=joints, hands=hands, orientation=hands[-1:] if held else ())
    assert robot.n_x == 3 * len(hands) + 3 * held
    rng = np.random.default_rng(3)
    demos = synthetic_demos(robot, rng)
    return robot, demos, learn_once(demos)  # a param's fixture is set up again when the tests' order returns to it


def test_demonstrations_x_is_pinocchio_fk(case):
    robot, demos, _ = case
    np.testing.assert_allclose(demos.x, pinocchio_hands(robot, demos.theta), atol=1e-10)


@pytest.mark.parametrize("space", ["latent", "joint"])
def test_reproductions_x_is_pinocchio_fk(case, space):
    robot, demos, skill = case
    o = demos.objects[0]
    for engine in ("auto", "python"):
        rep = reproduce(skill, robot, o, space=space, engine=engine, limits=False)
        np.testing.assert_allclose(rep.x, pinocchio_hands(robot, rep.theta), atol=1e-10)
    O = demos.objects[:3]
    for engine in ("numba", "numpy"):
        batch = reproduce_batch(skill, robot, O, space=space, engine=engine, limits=False)
        np.testing.assert_allclose(batch.x, pinocchio_hands(robot, batch.theta), atol=1e-10)


def test_horizon_x_is_pinocchio_fk(case):
    robot, demos, skill = case
    rep = optimize_trajectory(skill, robot, demos.objects[1], method="qp", iterations=3, limits=False)
    np.testing.assert_allclose(rep.x, pinocchio_hands(robot, rep.theta), atol=1e-10)
    if robot.orientation:  # casadi's exact kinematics in the NLP, orientation rows included
        rep = optimize_trajectory(skill, robot, demos.objects[1], method="nlp", iterations=3, limits=False)
        np.testing.assert_allclose(rep.x, pinocchio_hands(robot, rep.theta), atol=1e-10)


@pytest.mark.parametrize("space", ["latent", "joint"])
def test_controller_ticks_agree_on_unusual_robots(case, space):
    """The compiled tick (the kernel's kinematics) and the Python tick (pinocchio's) give the same
    commands, from measured postures off the plan and with a moving object."""
    robot, demos, skill = case
    o = demos.objects[0]
    rng = np.random.default_rng(5)
    for constraints in ([], [JointLimits(robot)]):
        compiled = Controller(skill, robot, space=space, constraints=constraints, limits=False)
        python = Controller(skill, robot, space=space, constraints=constraints, engine="python",
                            solver="daqp" if constraints else "analytic", limits=False)
        assert (compiled.engine, python.engine) == ("numba", "python")
        theta = compiled.reset(o)
        python.reset(o)
        while not compiled.done:
            measured = robot.clip(theta + rng.normal(0, 0.01, robot.n_joints))  # the plant does not follow exactly
            moved = o + 0.002 * compiled.j
            a = compiled.step(measured, object_position=moved)
            b = python.step(measured, object_position=moved)
            np.testing.assert_allclose(a, b, atol=1e-8)
            assert abs(compiled.H - python.H) <= 1e-8 * max(1.0, abs(python.H))
            theta = a

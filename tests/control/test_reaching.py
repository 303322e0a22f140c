"""Reaching what the demonstrations agree on (pbdqp.control.agreement), leave-one-out on real-like
recordings: each recording's target reached from its own start posture by a skill learned from the
others, and the same target pushed to twice its offset from the demonstrated centre."""

import warnings

import numpy as np
import pytest

from pbdqp import reproduce
from pbdqp.control.agreement import agreed_at_end, agreed_targets, moment_steps
from pbdqp.control.metric import targets
from pbdqp.learning.demos import DemoSet
from pbdqp.recordings.importer import import_recordings
from pbdqp.recordings.synthetic import write_reaching_set
from pbdqp.scenes import load

from learned import learn_once


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    robot = load("panda_cube").robot
    folder = tmp_path_factory.mktemp("reach")
    write_reaching_set(folder, robot, n=12, seed=5, fmt="csv", far_end=False, cut_short=False, extra_topics=False)
    return robot, import_recordings("reach", sorted(folder.glob("*.csv")), robot, write=False).demos


def test_the_targets_spread_over_20_cm(recorded):
    _, demos = recorded
    ends = demos.x[:, -1, :3]
    assert np.ptp(ends, axis=0).max() >= 0.2
    np.testing.assert_allclose(demos.objects[:, :3], ends)  # the object of a reach is where the hand ends


def test_leave_one_out_end_errors(recorded):
    """Every other recording held out in turn (6 of the 12: each fold learns on the 11 others, and the
    held-out six spread over the targets' range; `pbdqp evaluate`'s own test holds every one out):
    ends within 1 mm median and 5 mm at most of the held-out target and of that target pushed to
    twice its offset from the demonstrated centre, within the URDF's speeds."""
    robot, demos = recorded
    n = len(demos.theta)
    ends = demos.x[:, -1, :3]
    errors = {1: [], 2: []}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # held-out starts and pushed targets lie outside: said, expected
        for k in range(0, n, 2):
            keep = [i for i in range(n) if i != k]
            skill = learn_once(DemoSet(demos.t, demos.theta[keep], demos.x[keep], demos.h[keep], demos.objects[keep]))
            centre = demos.objects[keep, :3].mean(axis=0)
            for scale in (1, 2):
                target = centre + scale * (ends[k] - centre)
                rep = reproduce(skill, robot, target, space="joint", theta0=demos.theta[k, 0])
                errors[scale].append(np.linalg.norm(rep.x[-1, :3] - target))
                assert rep.reached, (k, scale, rep.final_error)
                speed = np.abs(np.diff(rep.theta, axis=0)) / np.diff(rep.t)[:, None]
                assert np.all(speed <= robot.max_velocity * (1 + 1e-9))  # within the URDF's velocity limits
    for scale in (1, 2):
        e = np.array(errors[scale])
        assert np.median(e) <= 0.001, (scale, e)
        assert e.max() <= 0.005, (scale, e)


def test_the_weights_at_the_end_are_the_demonstrations_own(recorded):
    """At the last steps the hand–target relation's covariance is the demonstrations' (+ (1 mm)²),
    worked out here from the recordings; earlier steps and the joint weights are the learned ones."""
    robot, demos = recorded
    skill = learn_once(demos)
    learned, agreed = targets(skill), agreed_targets(skill)
    assert agreed_at_end(skill).tolist() == [False, True]  # the hand in the world varies; seen from the target it does not
    last = skill.T - 1
    y = demos.x[:, last, :3] - demos.objects[:, :3]
    expected = np.cov(y.T) + 1e-6 * np.eye(3)
    A = learned.A["y"]
    np.testing.assert_allclose(A @ np.linalg.inv(agreed.W["y"][last]) @ A.T, expected, rtol=1e-6, atol=1e-12)
    first = skill.T - moment_steps(skill.T)  # the end's window: the last M steps
    np.testing.assert_array_equal(agreed.W["y"][:first], learned.W["y"][:first])
    np.testing.assert_array_equal(agreed.W["theta"], learned.W["theta"])
    np.testing.assert_array_equal(agreed.W["x"], learned.W["x"])

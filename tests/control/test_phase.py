"""The phase (pbdqp.control.phase, ``phase=True``): a skill that waits for a lagging arm, and is the
clock-driven paper's reproduction exactly when nothing holds the arm back."""

import warnings

import numpy as np
import pytest

from learned import learned
from pbdqp import Controller, optimize_trajectory, reproduce, reproduce_batch
from pbdqp.qp import HalfSpace, VelocityLimits
from pbdqp.scenes import grasp_points, outcome


def away_start(task, skill):
    """0.3 rad from the learned start in every joint, alternating signs, 5 cm inside the limits."""
    robot = task.robot
    centre = np.array(task.scene["object"]["position"], float)
    learned_start = reproduce(skill, robot, grasp_points(task.scene, centre, robot), limits=False, phase=False).theta[0]
    signs = np.where(np.arange(robot.n_joints) % 2 == 0, 1.0, -1.0)
    return np.clip(learned_start + 0.3 * signs, robot.lower + 0.05, robot.upper - 0.05)


def inside_positions(task, k=3, seed=7):
    """The scene's centre and k random positions inside its demonstrated spread."""
    centre = np.array(task.scene["object"]["position"], float)
    spread = np.array(task.scene["object"].get("spread", [0, 0, 0]), float)
    return [centre] + list(centre + np.random.default_rng(seed).uniform(-1, 1, (k, 3)) * spread)


def grasp_and_goal(rep, task):
    """The scene's largest grasp and goal distances (metres) of a reproduction."""
    res = outcome(rep, task.scene, task.robot)
    grasp = [d for d in res["grasp_distance"].values() if d is not None]
    return max(grasp) if grasp else np.inf, max(res["goal_distance"].values())


#: An arm slowed to 0.5 rad/s in every joint: from a far start it lags the skill (the joint space
#: joins a far start within the first steps at the URDF's speeds, :class:`pbdqp.qp.tasks.DampingTask`).
SLOW = (VelocityLimits(0.5),)


@pytest.mark.parametrize("name", ["bucket", "panda_cube", "baxter_box"])
def test_from_a_far_start_the_skill_waits_and_meets_grasp_and_goal(name):
    """From 0.3 rad away in every joint: grasp and goal within 1 cm at the centre and 3 random
    inside positions, the delay reported (with the default limits the joint space joins the
    start within the first steps: the skill need not wait). The Panda slowed to 0.5 rad/s: the
    skill waits 1.5–1.9 s and meets them; on the clock it misses them by 24–30 cm (the grasp
    happens on time, before the hand is there)."""
    task, skill = learned(name)
    robot, start = task.robot, away_start(task, skill)
    clock_misses, delays = 0, []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in inside_positions(task):
            o = grasp_points(task.scene, p, robot)
            rep = reproduce(skill, robot, o, theta0=start, phase=True)
            grasp, goal = grasp_and_goal(rep, task)
            assert grasp <= 0.01 and goal <= 0.01, (p, grasp, goal)
            assert rep.finished and rep.delay >= 0 and len(rep.t) >= skill.T and rep.phase[-1] == skill.T - 1
            delays.append(rep.delay)
            assert np.all(np.diff(rep.phase) >= 0) and np.all(np.diff(rep.phase) <= 1 + 1e-12)  # at most the learned pace
            np.testing.assert_allclose(np.diff(rep.t), skill.t[1] - skill.t[0])  # one control period per step
            clock = reproduce(skill, robot, o, theta0=start, phase=False)
            clock_misses += max(grasp_and_goal(clock, task)) > 0.01
    if name == "panda_cube":  # the test has teeth: a slow arm, where the skill waits
        for p in inside_positions(task):
            o = grasp_points(task.scene, p, robot)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rep = reproduce(skill, robot, o, theta0=start, constraints=SLOW)
                clock = reproduce(skill, robot, o, theta0=start, constraints=SLOW, phase=False)
            assert max(grasp_and_goal(rep, task)) <= 0.01 and rep.delay > 1.0 and rep.finished
            assert max(grasp_and_goal(clock, task)) > 0.1


def test_the_gripper_follows_the_phase():
    """The hand closes when the phase reaches the learned closing, not when the clock does (a slow
    arm from a far start, where the phase waits)."""
    task, skill = learned("bucket")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = reproduce(skill, task.robot, task.demos.objects[0], theta0=away_start(task, skill), phase=True, constraints=SLOW)
    learned_close = skill.hand_commands()[:, 0].argmax()
    close = rep.h[:, 0].argmax()
    assert close > learned_close  # later on the clock: the phase waited
    assert rep.phase[close] >= learned_close > rep.phase[close - 1]


def test_nothing_held_back_is_the_clock_driven_reproduction():
    """At the shipped positions and learned starts, the paced reproductions that did not wait equal
    phase=False's bit for bit (compiled batch; the Python step to 1e-12) for chess, bucket, the
    Panda and Baxter: within its tolerances the phase is the clock. Those that waited (chess: the
    hand 10.04 mm from its aim at the first step of the grasp's window, 1.0037 tolerances) waited one
    tick, and the rest of each task's contexts did not wait at all."""
    for name in ("chess", "bucket", "panda_cube", "baxter_box"):
        task, skill = learned(name)
        robot, O = task.robot, task.demos.objects
        paced, clock = reproduce_batch(skill, robot, O, phase=True), reproduce_batch(skill, robot, O, phase=False)
        assert clock.theta.shape == (len(O), skill.T, robot.n_joints) and paced.finished.all()
        still = paced.delay == 0
        assert still.sum() >= len(O) - 2 and np.all(paced.delay[~still] <= skill.t[1] + 1e-9), name
        np.testing.assert_array_equal(paced.theta[still, :skill.T], clock.theta[still])
        np.testing.assert_array_equal(paced.phase[still, :skill.T], np.tile(np.arange(skill.T), (int(still.sum()), 1)))
        for o in O[still][:2]:
            one = reproduce(skill, robot, o, engine="python", solver="daqp", phase=True)
            np.testing.assert_allclose(one.theta, reproduce(skill, robot, o, engine="python", solver="daqp", phase=False).theta,
                                       atol=1e-12)


@pytest.mark.parametrize("engine", ["auto", "python"])
def test_a_held_arm_makes_the_controller_wait(engine):
    """The Controller fed a measured posture frozen for 0.5 s while the Panda reaches for the cube
    (from step 40, the grasp at 50), then released: the skill waits (0.28 s) and grasps and places
    within 1 cm; on the clock the hand closes 75 mm from the cube. (Held in the transport instead,
    the clock-driven arm catches up before the release: there the phase need not wait.)"""
    task, skill = learned("panda_cube")
    robot, o = task.robot, task.demos.objects[0]
    dt = skill.t[1] - skill.t[0]
    frozen = range(40, 40 + int(round(0.5 / dt)))

    def run(phase):
        controller = Controller(skill, robot, engine=engine, phase=phase)
        command = measured = controller.reset(o)
        tick = 0
        while not controller.done:
            if tick not in frozen:
                measured = command  # the arm follows its commands, except while it is held
            command = controller.step(measured)
            tick += 1
        _, _, found, _ = controller.outcome(command)
        return max(m["error"] for m in found if m["kind"] in ("grasp", "release", "end")), controller

    waited, controller = run(True)
    assert controller.finished and controller.elapsed > skill.t[-1] - skill.t[0] + 0.1  # it waited
    assert waited <= 0.01
    clock, controller = run(False)
    assert clock > 0.05 and controller.elapsed == pytest.approx(skill.t[-1] - skill.t[0])  # the clock does not wait


def test_paced_batches_are_the_paced_reproductions():
    """reproduce_batch paces every context itself: from a far start, each context's postures equal
    its own reproduce (compiled: exactly), the contexts that end earlier held at their end."""
    task, skill = learned("bucket")
    robot, O = task.robot, task.demos.objects[:3]
    start = away_start(task, skill)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        batch = reproduce_batch(skill, robot, O, theta0=start)
        for b in range(len(O)):
            one = reproduce(skill, robot, O[b], theta0=start)
            N = len(one.t)
            np.testing.assert_array_equal(batch.theta[b, :N], one.theta)
            np.testing.assert_array_equal(batch.phase[b, :N], one.phase)
            assert np.all(batch.theta[b, N:] == one.theta[-1]) and batch.delay[b] == one.delay
            assert batch.reached[b] == one.reached and np.array_equal(batch.h[b, :N], one.h)


def test_where_waiting_cannot_help_the_phase_goes_on_and_says_what_it_missed():
    """A half-space that keeps the hand 5 cm above the grasp: the lag stops shrinking, so after a
    fifth of the skill of no progress (STALL_WINDOW) the phase goes on at its pace; the reproduction
    finishes within 1.5 × the skill's duration, not reached, the grasp missed by the half-space's
    5 cm. (Before the rule it waited until max_duration ran out: 3 × the duration, "did not finish".)"""
    from pbdqp.control.kernels.phase import STALL_WINDOW

    task, skill = learned("panda_cube")
    robot, o = task.robot, task.demos.objects[0]
    above = HalfSpace(robot.hand_names[0], [0, 0, 1], float(o[2]) + 0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = reproduce(skill, robot, o, constraints=[above], phase=True)
    duration = skill.t[-1] - skill.t[0]
    assert rep.finished and not rep.reached and rep.phase[-1] == skill.T - 1
    assert STALL_WINDOW * duration <= rep.delay <= 0.5 * duration
    grasp = next(m for m in rep.moments if m["kind"] == "grasp")
    assert not grasp["met"] and grasp["error"] >= 0.045 and "missed the grasp" in rep.missed
    with pytest.raises(ValueError, match="max_duration must be ≥ 1"):
        reproduce(skill, robot, o, phase=True, max_duration=0.5)


def waited_in_all(ratios, lag=0.0, last=100, gain=1.0):
    """Skill steps the phase falls behind the clock (Σ (1 − rate) · advance, advance 1) over a
    sequence of lag ratios, one per tick, with the compiled rule and the plain one (asserted equal)."""
    from pbdqp.control.kernels import phase

    out = []
    for waited_rate, rate in ((phase.waited_rate, phase.rate), (phase.waited_rate_py, phase.rate_py)):
        wait, behind, lags = phase.new_wait(), 0.0, np.full(3, lag)
        for ratio in ratios:
            behind += 1.0 - waited_rate(ratio, rate(ratio, gain), wait, lags, 1.0, last)
        out.append(behind)
    assert out[0] == pytest.approx(out[1], abs=1e-12)
    return out[0]


def test_the_waits_of_a_reproduction_add_up_to_half_the_skill_at_most():
    """Hand-worked: a lag ratio of 3 (rate 1/5 at gain 1) that never falls is given up after one
    window of STALL_WINDOW × 100 skill steps: the phase fell (1 − 1/5) × 20 = 16 steps behind over
    the 25 ticks it took. A ratio whose excess halves every window (progress, so the windows go on)
    is cut at WAIT_BUDGET × 100 = 50 steps, exactly; the same ratios with the arm held back (lag
    above HELD) are waited for, beyond the budget."""
    from pbdqp.control.kernels.phase import HELD, STALL_WINDOW, WAIT_BUDGET

    assert STALL_WINDOW == 0.2 and WAIT_BUDGET == 0.5  # the hand-worked numbers below
    assert waited_in_all([3.0] * 400) == pytest.approx(16.0, abs=1.0)  # the window's last tick may add one fraction
    slow = [1.0 + 2.0 * 0.5 ** (i / 60.0) for i in range(2000)]  # excess halving every 60 ticks
    assert waited_in_all(slow) == pytest.approx(50.0, abs=1e-9)
    assert waited_in_all(slow, lag=2 * HELD) > 60.0  # all of it: 70 steps


def test_an_arm_held_for_good_makes_the_controller_wait_until_max_duration():
    """The Controller fed a measured posture frozen from step 40 on (an arm held for good): the
    skill waits for it — a held arm is no reason to go on — until max_duration, then is done
    without having finished."""
    task, skill = learned("panda_cube")
    robot, o = task.robot, task.demos.objects[0]
    controller = Controller(skill, robot, max_duration=1.5)
    command = measured = controller.reset(o)
    tick = 0
    while not controller.done:
        if tick < 40:
            measured = command
        command = controller.step(measured)
        tick += 1
    assert not controller.finished and controller.j < 50  # held before the grasp (step 50)
    assert controller.elapsed == pytest.approx(1.5 * (skill.t[-1] - skill.t[0]), abs=skill.t[1] - skill.t[0])


def test_the_whole_horizon_keeps_the_greedy_starts_phase():
    """optimize_trajectory from a far start with a slow arm: the paced greedy start's N postures and
    phases, the plan never worse than it, and the phase=False plan the clock's T postures."""
    task, skill = learned("bucket")
    robot, o = task.robot, task.demos.objects[0]
    start = away_start(task, skill)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        greedy = reproduce(skill, robot, o, theta0=start, solver="daqp", constraints=SLOW)
        plan = optimize_trajectory(skill, robot, o, theta0=start, constraints=SLOW)
        clock = optimize_trajectory(skill, robot, o, theta0=start, phase=False, constraints=SLOW)
    assert len(greedy.t) > skill.T and plan.theta.shape == greedy.theta.shape and clock.theta.shape[0] == skill.T
    np.testing.assert_array_equal(plan.phase, greedy.phase)
    assert plan.stats["objective"] <= plan.stats["objective_greedy"] * (1 + 1e-9)
    assert plan.stats["H_greedy"] == pytest.approx(greedy.H[1:].sum(), rel=1e-9)

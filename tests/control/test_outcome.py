"""Honest outcomes (pbdqp.control.outcome): a context outside the demonstrations is said, with how
far; a reproduction that misses what the demonstrations agree on says reached = False; one that
runs away from its target is flagged with the reason."""

import warnings

import numpy as np
import pytest

from pbdqp import Controller, reproduce, reproduce_batch
from pbdqp.errors import DivergenceWarning, ExtrapolationWarning
from pbdqp.qp import HalfSpace
from learned import learned


@pytest.fixture(scope="module")
def chess():
    task, skill = learned("chess")
    return task, task.robot, skill


def box_distance(point, points):
    """The distance (m) of a point to the axis-aligned box of points (n, 3), worked out by hand."""
    gap = np.maximum(points.min(axis=0) - point, 0) + np.maximum(point - points.max(axis=0), 0)
    return float(np.linalg.norm(gap))


def recorded(*args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rep = reproduce(*args, **kwargs)
    return rep, caught


def test_inside_the_demonstrations_nothing_is_said(chess):
    task, robot, skill = chess
    rep, caught = recorded(skill, robot, task.demos.objects[0], space="joint")
    assert not [w for w in caught if issubclass(w.category, (ExtrapolationWarning, DivergenceWarning))]
    assert rep.extrapolated is False and rep.extrapolation == {}
    assert rep.reached is True and rep.diverged is None
    (name, final), = rep.final_error.items()  # the one relation the demonstrations agree on at the end
    assert name == "hand r_hand from the object" and final["error"] <= final["tolerance"] <= 0.02


def test_an_object_outside_is_said_in_mm_and_in_spreads(chess):
    task, robot, skill = chess
    objects = task.demos.objects[:, :3]
    o = objects.mean(axis=0) + [0.3, 0.0, 0.0]  # 30 cm off: the hand is pulled after the piece, then away again
    rep, caught = recorded(skill, robot, o, space="joint", phase=False)  # on the clock: pulled after it, then away
    outside = box_distance(o, objects)
    spread = float(np.ptp(objects, axis=0).max())
    said = [str(w.message) for w in caught if issubclass(w.category, ExtrapolationWarning)]
    assert len(said) == 1
    assert f"{1e3 * outside:.0f} mm outside the demonstrated ones" in said[0]
    assert f"{outside / spread:.1f}× their spread of {1e3 * spread:.0f} mm" in said[0]
    assert rep.extrapolated is True
    assert rep.extrapolation["object"]["outside"] == pytest.approx(outside)
    assert rep.extrapolation["object"]["times"] == pytest.approx(outside / spread)
    # the hand ends far from the piece: reached is False, and the run away from it is flagged
    final = rep.final_error["hand r_hand from the object"]
    assert final["error"] > final["tolerance"] and rep.reached is False
    assert rep.diverged and "hand r_hand from the object moved away" in rep.diverged
    assert [w for w in caught if issubclass(w.category, DivergenceWarning)]
    paced, _ = recorded(skill, robot, o, space="joint")  # paced: the skill waits for the piece, sees waiting no longer helps, goes on
    assert paced.finished and not paced.reached
    assert "hand r_hand from the object" in paced.missed and "did not finish" not in paced.missed


def test_a_start_posture_outside_is_said(chess):
    task, robot, skill = chess
    starts = task.demos.theta[:, 0]
    theta0 = starts.mean(axis=0).copy()
    theta0[3] = starts[:, 3].max() + 0.3
    rep, caught = recorded(skill, robot, task.demos.objects[0], space="joint", theta0=theta0)
    said = [str(w.message) for w in caught if issubclass(w.category, ExtrapolationWarning)]
    assert len(said) == 1 and f"joint {robot.joint_names[3]} is 0.30 rad outside the demonstrated starts" in said[0]
    assert rep.extrapolation["start posture"]["outside"] == pytest.approx(0.3)


def test_a_task_frame_outside_is_said():
    task, skill = learned("chess_goal")
    robot = task.robot
    goals = task.demos.frames["goal"]
    frames = {"goal": goals[0].copy()}
    frames["goal"][:3, 3] = goals[:, :3, 3].max(axis=0) + [0.05, 0.0, 0.0]
    o = task.demos.objects[0][:3]
    rep, caught = recorded(skill, robot, o, space="joint", frames=frames)
    said = [str(w.message) for w in caught if issubclass(w.category, ExtrapolationWarning)]
    assert len(said) == 1 and "the frame goal is" in said[0]
    assert rep.extrapolation["frame goal"]["outside"] == pytest.approx(box_distance(frames["goal"][:3, 3], goals[:, :3, 3]))


def test_a_constraint_that_keeps_the_hand_off_its_target_gives_reached_false(chess):
    """Inside the demonstrations, but a plane 3 cm before where the demonstrations end the hand
    (across the way from the hand's start): no extrapolation, and the outcome says the hand did not
    get there."""
    task, robot, skill = chess
    o = task.demos.objects[0]
    end = o[:3] + (task.demos.x[:, -1, :3] - task.demos.objects[:, :3]).mean(axis=0)  # where the hand should end
    start = reproduce(skill, robot, o, space="joint").x[0, :3]
    normal = (start - end) / np.linalg.norm(start - end)
    offset = float(normal @ end) + 0.03
    assert normal @ start > offset  # the hand starts on the allowed side
    rep, caught = recorded(skill, robot, o, space="joint", constraints=[HalfSpace("r_hand", normal, offset)])
    assert rep.extrapolated is False
    # the plane held, linearised at each step: within the second-order error of the steps pressed against it
    assert (rep.x[:, :3] @ normal).min() >= offset - 2e-3
    final = rep.final_error["hand r_hand from the object"]
    assert final["error"] >= 0.03 - 1e-3 > final["tolerance"] and rep.reached is False


def test_batch_outcomes_equal_the_single_ones(chess):
    task, robot, skill = chess
    O = np.array([task.demos.objects[0], task.demos.objects[:, :6].mean(axis=0) + np.tile([0.2, 0, 0], 2)])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        batch = reproduce_batch(skill, robot, O, space="joint")
    said = [str(w.message) for w in caught if issubclass(w.category, ExtrapolationWarning)]
    assert len(said) == 1 and said[0].startswith("extrapolating: 1 of 2 contexts")
    for b, o in enumerate(O):
        one, _ = recorded(skill, robot, o, space="joint")
        assert batch.extrapolated[b] == one.extrapolated
        assert batch.reached[b] == one.reached
        assert batch.diverged[b] == one.diverged
        (name,) = batch.final_error["relations"]
        assert batch.final_error["error"][b, 0] == pytest.approx(one.final_error[name]["error"], abs=1e-9)


@pytest.mark.parametrize("engine", ["auto", "python"])
def test_a_controller_whose_object_runs_away_is_flagged(chess, engine):
    """The object moves away 4 cm per tick (faster than the arm may follow): the controller says so."""
    task, robot, skill = chess
    o = task.demos.objects[0].copy()
    controller = Controller(skill, robot, space="joint", engine=engine)
    theta = controller.reset(o)
    assert controller.extrapolation == {}
    step = np.tile([0.0, -0.04, 0.0], robot.n_hands)
    fed = [(theta, o)]
    while not controller.done and controller.diverged is None:
        o = o + step
        theta = controller.step(theta, object_position=o)
        fed.append((theta, o))
    assert controller.diverged and "moved away from its learned relation" in controller.diverged
    assert controller.j < controller.T - 1  # flagged while running, not at the end
    reached, final, found, diverged = controller.outcome(theta)
    assert reached is False and not all(m["met"] for m in found)
    # asked at every tick (the views made once per posture) = asked once, at the end, by a controller fed the same
    replay = Controller(skill, robot, space="joint", engine=engine)
    replay.reset(fed[0][1])
    for (measured, _), (_, moved) in zip(fed[:-1], fed[1:]):
        replay.step(measured, object_position=moved)
    again = replay.outcome(theta)
    assert again[0] == reached and again[3] == diverged
    assert {k: v["error"] for k, v in again[1].items()} == pytest.approx({k: v["error"] for k, v in final.items()}, abs=1e-12)


def test_a_controller_says_an_extrapolated_context_at_reset(chess):
    task, robot, skill = chess
    controller = Controller(skill, robot, space="joint")
    with pytest.warns(ExtrapolationWarning, match="mm outside the demonstrated ones"):
        controller.reset(task.demos.objects[:, :3].mean(axis=0) + [0.2, 0.0, 0.0])
    assert controller.extrapolation["object"]["outside"] > 0.1


def test_a_grasp_and_a_release_each_met_can_still_put_the_object_down_beyond_its_tolerance():
    """Hand-worked from a demonstration (pbdqp.control.agreement.placements): where the
    demonstrations put the sugar box, o + x(release) − x(grasp), is the scene's goal within 1 mm;
    the first demonstration judged as a reproduction places it. The same hand path with the box
    6 mm off along x (the grasp and the via-points seen from the box 6 mm off: met) and the hand
    moved a further 6 mm along x from halfway to the release on (the release 6 mm off: met) puts the box 12 mm from where the
    demonstrations put it: the placement is missed, and reached is False; the scene's own
    evaluation (the box moved with the hand) finds it 12 mm from the goal too."""
    from pbdqp.control.agreement import demonstrated_values, placements
    from pbdqp.control.outcome import judge
    from pbdqp.control.plan import skill_plan
    from pbdqp.learning.frames import with_orientation_rows

    task, skill = learned("sugar_right")
    robot = task.robot
    (placed,) = placements(skill)
    goal = np.array(task.scene["goal"]["position"], float)
    assert np.linalg.norm(placed.target - goal) < 1e-3 and placed.world
    values = demonstrated_values(skill)
    x, y, o = values["x"][0].copy(), values["y"][0].copy(), skill.demos.objects[0].copy()
    np.testing.assert_allclose(y, x - with_orientation_rows(o, x.shape[1]))  # one frame, the object's: y = x − o
    ok, _, found, _ = judge(skill_plan(skill, robot.hand_names, 1e6).judgement, x, y, o)
    assert ok and found[-1]["kind"] == "placement" and found[-1]["error"] < 0.002
    h = 3 * placed.hand
    o[h] += 0.006
    later = (placed.grasp + placed.release) // 2
    assert not [m for m in found if later <= m["step"] < placed.release]  # no moment where the hand moved alone
    x[later:, h] += 0.006
    y = x - with_orientation_rows(o, x.shape[1])
    ok, _, found, _ = judge(skill_plan(skill, robot.hand_names, 1e6).judgement, x, y, o)
    moments, (placement,) = found[:-1], found[-1:]
    assert all(m["met"] for m in moments) and not ok
    assert placement["error"] == pytest.approx(0.012, abs=0.002) and not placement["met"]
    carried = o[h:h + 3] + x[placed.release, h:h + 3] - x[placed.grasp, h:h + 3]  # the box moved with the hand
    assert np.linalg.norm(carried - goal) > 0.01

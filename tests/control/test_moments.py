"""Judged by the task, not by the end (pbdqp.control.agreement.moments, pbdqp.control.outcome):
the moments the demonstrations agree on found from them, the controller aiming at the
demonstrations' own values there, and ``reached`` never saying yes to a missed grasp or goal.

The independent evidence is the scene's own evaluation (pbdqp.scenes.evaluate.outcome: where the
hand is when its gripper closes, where the object ends once carried), which knows nothing of
moments or weights, and the demonstrations' raw arrays."""

import warnings

import numpy as np
import pytest

from learned import learned
from pbdqp import reproduce
from pbdqp.control.agreement import AGREEMENT, moments
from pbdqp.learning.frames import yaw_of
from pbdqp.qp import Collisions
from pbdqp.scenes import available, grasp_points, tasks_root
from pbdqp.scenes.evaluate import outcome
from pbdqp.scenes.folders import evaluation_contexts, nominal_frames, task_parameterized

TASKS = [name for name in available() if (tasks_root() / name / "demos.npz").is_file()]  # taught ones (not learned here)


def run_rows(name):
    """(result, reproduction) per context of ``pbdqp run NAME``: the demonstrated centre and the
    scene's test positions, reproduced with the defaults (and the scene's obstacles avoided), as
    the CLI does."""
    task, skill = learned(name)
    robot = task.robot
    contexts = evaluation_contexts(task.scene)
    centre = np.array(task.scene["object"]["position"], float)
    if not any(np.allclose(p, centre) for p, _ in contexts):
        contexts.insert(0, (centre, nominal_frames(task.scene, centre) if task_parameterized(task.scene) else {}))
    constraints = [Collisions(robot, task.obstacles)] if task.obstacles else []
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the test positions outside the demonstrations are said: expected
        for p, frames in contexts:
            o = grasp_points(task.scene, p, robot, yaw=yaw_of(frames["object"]) if frames else 0.0)
            rep = reproduce(skill, robot, o, frames=frames or None, constraints=constraints)
            rows.append((outcome(rep, task.scene, robot), rep))
    return rows


def beyond_tolerance(result, scene) -> bool:
    """The scene's own verdict: a grasp or the goal missed by more than its tolerance."""
    tol = float(scene["goal"].get("tolerance", 0.01))
    grasp = [d for d in result["grasp_distance"].values()]
    return any(d is None or d > tol for d in grasp) or max(result["goal_distance"].values()) > tol


@pytest.mark.parametrize("name", TASKS)
def test_reached_never_says_yes_to_a_missed_grasp_or_goal(name):
    """Every row of every shipped task's `pbdqp run`: ``reached`` yes only where the scene's own
    evaluation finds grasp and goal within tolerance; a miss names the moment, its step and error.
    (Before the moments were judged, chess's fourth row said yes with grasp 19.7 mm, goal 80 mm, and
    bucket's, sugar_left's and sugar_right's outside rows likewise with grasps 37–60 mm off.)"""
    task, skill = learned(name)
    for result, rep in run_rows(name):
        if beyond_tolerance(result, task.scene):
            assert rep.reached is False, (name, result["object_position"], result["grasp_distance"], result["goal_distance"])
            # a miss named (kind, step, error), or the skill waited for it until max_duration ran out
            assert (rep.missed.startswith("missed the ") and " mm off (tolerance " in rep.missed) or \
                (rep.missed.startswith("did not finish: ") and not rep.finished and ": not come to" in rep.missed)
        if rep.reached is False:
            missed = [m for m in rep.moments if not m["met"]]
            assert missed and all(m["error"] > m["tolerance"] or np.isnan(m["error"]) and not rep.finished for m in missed)


def test_chess_inside_rows_are_reached_and_grasped_within_millimetres():
    """`pbdqp run chess`: the three positions inside the demonstrations reached, grasp and goal
    within 1 cm by the scene's evaluation; the one outside (0.6× their spread) is judged the same
    way (reached exactly when the scene finds the piece taken and put down)."""
    task, _ = learned("chess")
    rows = run_rows("chess")
    for result, rep in rows:
        assert rep.reached == (not beyond_tolerance(result, task.scene)), result["object_position"]
    inside = [(result, rep) for result, rep in rows if not rep.extrapolation]
    assert len(inside) == 3
    for result, rep in inside:
        assert rep.reached and max(result["grasp_distance"].values()) <= 0.01 and max(result["goal_distance"].values()) <= 0.01


@pytest.mark.parametrize("name", ["baxter_box", "panda_cube"])
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_grasp_and_goal_within_a_centimetre_at_random_inside_positions(name):
    """Baxter's two-handed box lift and the Panda's cube, the default controller (joint space, the
    robot's limits) at 10 object positions drawn uniformly inside the demonstrated spread: grasp
    and goal within 1 cm by the scene's evaluation, and said reached."""
    task, skill = learned(name)
    robot = task.robot
    centre = np.array(task.scene["object"]["position"], float)
    spread = np.array(task.scene["object"]["spread"], float)
    rng = np.random.default_rng(2026)
    worst = 0.0
    for _ in range(10):
        p = centre + rng.uniform(-1.0, 1.0, 3) * spread
        rep = reproduce(skill, robot, grasp_points(task.scene, p, robot))
        result = outcome(rep, task.scene, robot)
        error = max(max(result["grasp_distance"].values()), max(result["goal_distance"].values()))
        worst = max(worst, error)
        assert error <= 0.01 and rep.reached, (p, result["grasp_distance"], result["goal_distance"], rep.missed)
    assert worst > 0.0


def test_the_grasp_is_a_moment_found_from_the_demonstrations():
    """chess: the grasp is found where the gripper closes, from each demonstration's own closing
    (worked out here from the raw arrays: the hand–piece vector at each demonstration's first
    closed step); the end is a moment; every moment is one the demonstrations agree on."""
    task, skill = learned("chess")
    found = moments(skill)
    grasp = [m for m in found if m.kind == "grasp"]
    assert len(grasp) == 1
    demos = skill.demos  # the demonstrations as the skill keeps them: aligned to its T steps (DTW)
    c = int(np.flatnonzero(skill.hand_commands()[:, 0] > 0.5)[0])  # where the learned command closes
    assert grasp[0].step == c
    closing = []
    for h in demos.h[:, :, 0] > 0.5:  # each demonstration's own closing nearest to it
        steps = [j for j in range(1, len(h)) if h[j] and not h[j - 1]]
        closing.append(min(steps, key=lambda j: abs(j - c)))
    at = np.array([demos.x[i, j, :3] - demos.objects[i, :3] for i, j in enumerate(closing)])
    np.testing.assert_allclose(grasp[0].target, at.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(grasp[0].cov, np.cov(at.T), atol=1e-15)
    assert any(m.kind == "end" and m.step == skill.T - 1 for m in found)
    assert all(3 * m.sigma <= AGREEMENT for m in found)

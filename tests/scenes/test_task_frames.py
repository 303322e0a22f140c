"""What task frames must show: a turned chess piece pushed along its own axis, a goal square given
at run time, both at hidden poses inside the demonstrated spreads, with the paper's controller and
with the joint-space QP with limits; the paper's model on the same data fails them. And the
teacher, scene checks and command line for frames."""

import json

import numpy as np
import pytest

from pbdqp import reproduce
from pbdqp.cli import main
from pbdqp.control.context import context
from pbdqp.learning.frames import yaw_of, yaw_transform
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points, load, teach
from pbdqp.scenes.evaluate import outcome
from pbdqp.scenes.folders import draw_contexts, evaluation_contexts, load_scene
from pbdqp.scenes.teacher import demonstrate
from learned import learn_once, learned

CONTROLLERS = {"paper (latent, analytic)": dict(space="latent"), "joint QP with limits": dict(space="joint", limits=True)}


def run(skill, robot, task, p, yaw, frames, kw):
    kw = dict(kw)
    constraints = [JointLimits(robot)] if kw.pop("limits", False) else []
    rep = reproduce(skill, robot, grasp_points(task.scene, p, robot, yaw=yaw), constraints=constraints,
                    frames=frames if skill.frames else None, **kw)
    rep.frames = frames  # the paper's skill is judged against the same goal
    return outcome(rep, task.scene, robot)


@pytest.mark.parametrize("name", ["chess_turned", "chess_goal"])
def test_hidden_poses_are_grasped_and_placed(name, rng):
    task, tp = learned(name)
    robot = task.robot
    paper = learn_once(task.demos.replace(frames={}))  # the paper's skill of the same demonstrations
    assert tp.frames is not None and paper.frames is None
    tol = task.scene["goal"]["tolerance"]
    paper_misses = 0
    for p, yaw, frames in draw_contexts(task.scene, rng, 6, yaw=(0.15, 0.3)):  # |yaw| 0.15–0.3 rad
        for label, kw in CONTROLLERS.items():
            res = run(tp, robot, task, p, yaw, frames, kw)
            assert res["grasp_distance"]["r_hand"] <= tol, (label, p, yaw, res)
            assert res["goal_distance"]["r_hand"] <= tol, (label, p, yaw, res)
        if run(paper, robot, task, p, yaw, frames, CONTROLLERS["paper (latent, analytic)"])["goal_distance"]["r_hand"] > tol:
            paper_misses += 1
    assert paper_misses >= 4  # the paper's model learns the push in the world's axes / relative to the piece only


def test_the_push_follows_the_pieces_own_axis(rng):
    """chess_turned: the piece ends 8 cm along its own forward axis, not along the world's x."""
    task, skill = learned("chess_turned")
    p = np.array(task.scene["object"]["position"])
    yaw = 0.28
    frames = {"object": yaw_transform(p, yaw)}
    res = run(skill, task.robot, task, p, yaw, frames, CONTROLLERS["joint QP with limits"])
    moved = np.array(res["object_final"]["r_hand"]) - p
    assert np.degrees(abs(np.arctan2(moved[1], moved[0]) - yaw)) < 4.0
    assert abs(np.linalg.norm(moved[:2]) - 0.08) < 0.01


def test_the_teacher_turns_keyframes_with_the_object(hoap2):
    scene = load_scene(load("chess_turned").path / "scene.toml")
    p = np.array(scene["object"]["position"])
    t, theta, h, o, target = demonstrate(scene, hoap2, np.random.default_rng(1), object_position=p, object_yaw=0.3)
    closed = np.flatnonzero(h[:, 0] > 0.5)
    pushed = target[closed[-1], :3]  # where the hand is when it lets go: 8 cm along the piece's axis
    np.testing.assert_allclose(pushed, p + yaw_transform(p, 0.3)[:3, :3] @ [0.08, 0.0, 0.0], atol=1e-9)


def test_scene_frames_are_checked(tmp_path):
    text = (load("chess_goal").path / "scene.toml").read_text()
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "scene.toml").write_text(text.replace('frame = "goal"\nposition = [0.0, 0.0, 0.0]\nclosed = true',
                                                              'frame = "gaol"\nposition = [0.0, 0.0, 0.0]\nclosed = true'))
    with pytest.raises(ValueError, match="unknown frame 'gaol'"):
        load("bad", tmp_path)
    (tmp_path / "bad" / "scene.toml").write_text(text.replace("[frames.goal]", "[frames.object]"))
    with pytest.raises(ValueError, match="may not be named 'object'"):
        load("bad", tmp_path)
    scene = load("chess_goal").scene
    contexts = evaluation_contexts(scene)
    assert len(contexts) == len(scene["test"]["positions"])
    np.testing.assert_allclose(contexts[1][1]["goal"][:3, 3], scene["test"]["frames"]["goal"][1])
    assert yaw_of(evaluation_contexts(load("chess_turned").scene)[2][1]["object"]) == pytest.approx(-0.25)


@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_the_command_line_takes_yaw_and_frames(tmp_path, capsys, shared_learning):
    assert main(["run", "chess_turned", "--object", "0.12", "-0.08", "-0.05", "--yaw", "0.2", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    row = next(line for line in printed.splitlines() if line.split()[:3] == ["0.12", "-0.08", "-0.05"])
    assert "yaw [rad]" in printed and row.split()[3] == "0.2"  # the table names the pose
    res = json.loads((tmp_path / "chess_turned" / "results.json").read_text())["results"][0]
    assert res["object_yaw"] == pytest.approx(0.2) and res["goal_distance"]["r_hand"] <= 0.01
    assert main(["run", "chess_goal", "--object", "0.12", "-0.08", "-0.05", "--frame", "goal", "0.19", "-0.07", "-0.05",
                 "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "chess_goal" / "results.json").read_text())["results"][0]
    assert res["frames"]["goal"]["position"] == pytest.approx([0.19, -0.07, -0.05])
    assert res["goal_distance"]["r_hand"] <= 0.01
    capsys.readouterr()
    assert main(["run", "chess", "--object", "0.12", "-0.08", "-0.05", "--yaw", "0.2", "--out", str(tmp_path)]) == 2
    assert "no task frames" in capsys.readouterr().err
    assert main(["run", "chess_goal", "--object", "0.12", "-0.08", "-0.05", "--frame", "goal", "0.19", "--out", str(tmp_path)]) == 2
    assert "X Y Z [YAW]" in capsys.readouterr().err
    assert main(["map", "chess_goal", "--grid", "4", "--frame", "goal", "0.19", "-0.07", "-0.05", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "chess_goal" / "cost_map.npz").is_file()


def test_a_two_handed_object_with_grasp_offsets_turns(tmp_path):
    """The bucket (a grasp point per hand, 5.5 cm apart) turned between demonstrations: the offsets
    are learned in the object's frame, a pose alone gives both handles turned, both engines agree."""
    (tmp_path / "bucket_turned").mkdir()
    text = (load("bucket").path / "scene.toml").read_text().replace('name = "bucket"', 'name = "bucket_turned"')
    (tmp_path / "bucket_turned" / "scene.toml").write_text(text.replace("[object]\n", "[object]\nyaw_spread = 0.3\n", 1))
    task = load("bucket_turned", tmp_path)
    demos = teach(task.scene, task.robot, n=6)
    offsets = task.scene["object"]["offsets"]
    np.testing.assert_allclose(demos.object_offsets(), [offsets["r_hand"], offsets["l_hand"]], atol=1e-12)
    skill = learn_once(demos)
    p = np.array(task.scene["object"]["position"])
    pose = yaw_transform(p, 0.12)
    handles = context(skill, 2, None, {"object": pose}).o[0]
    np.testing.assert_allclose(handles, grasp_points(task.scene, p, task.robot, yaw=0.12), atol=1e-12)
    between = handles[3:6] - handles[0:3]  # right handle → left handle: along the bucket's turned y axis
    assert np.arctan2(between[1], between[0]) == pytest.approx(np.pi / 2 + 0.12)
    fast = reproduce(skill, task.robot, None, frames={"object": pose}, space="joint")
    slow = reproduce(skill, task.robot, None, frames={"object": pose}, space="joint", engine="python")
    np.testing.assert_allclose(fast.theta, slow.theta, atol=1e-9)

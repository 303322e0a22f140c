"""Any fixed-base URDF robot, first-class: scenes declare their robot, skills record it, the teacher,
the controller and the playback work for a Panda and a bimanual Baxter (example-robot-data)."""

import base64
import fcntl
import json
import re
import shutil

import numpy as np
import pytest

from commands import run_cli
from pbdqp import Robot, Skill, reproduce
from pbdqp.kinematics.packages import resolve
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points, load, teach
from pbdqp.scenes.evaluate import outcome
from pbdqp.scenes.folders import scene_robot
from pbdqp.scenes.teacher import mirror_demos
from learned import learned

pytest.importorskip("cmeel", reason="example-robot-data is not installed (pip install \"pbdqp[robots]\")")

PANDA_URDF = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"


cli = run_cli  # pbdqp's command line in this process (tests/commands.py)


@pytest.fixture(scope="module", params=["panda_cube", "baxter_box"])
def taught(request, tmp_path_factory, worker_id):
    """A task folder holding only the shipped scene file, taught and run through the command line:
    once per test session (the first test worker to ask does it under a file lock, the others read
    its folder; a module fixture would otherwise run in every worker that takes one of the tests)."""
    name = request.param
    base = tmp_path_factory.getbasetemp()
    shared = base if worker_id == "master" else base.parent  # the session's folder, shared by its workers
    folder = shared / f"taught-{name}"
    root, out = folder / "tasks", folder / "out"
    with open(shared / f"taught-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / "done").exists():
            (root / name).mkdir(parents=True, exist_ok=True)
            shutil.copy(load(name).path / "scene.toml", root / name / "scene.toml")
            proc = cli("teach", name, "--tasks", str(root))
            assert proc.returncode == 0, proc.stderr
            proc = cli("run", name, "--tasks", str(root), "--out", str(out))
            assert proc.returncode == 0, proc.stderr
            (folder / "done").write_text("")
    task = load(name, root)
    # the skill the command learned and saved (the same as learn(task.demos): learning is deterministic)
    return task, Skill.load(out / name / "skill.npz"), json.loads((out / name / "results.json").read_text())


def random_inside(task, rng, n):
    centre = np.array(task.scene["object"]["position"], float)
    spread = np.array(task.scene["object"]["spread"], float)
    return centre + rng.uniform(-1, 1, (n, 3)) * spread


def test_the_command_line_uses_the_scenes_robot(taught):
    task, skill, results = taught
    assert skill.robot["name"] == task.robot.identity()["name"] != "hoap2"
    inside = [r for r in results["results"] if r["inside_demonstrated_range"]]
    assert inside and all(r["grasp_reached"] and r["goal_reached"] for r in inside), inside


@pytest.mark.parametrize("controller", ["default", "paper", "joint QP with limits, daqp"])
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_grasp_and_goal_within_1cm_at_random_inside_positions(taught, controller):
    """The default (pbdqp run's: joint space, the robot's limits), the paper's (latent space, no
    limits) and the default with another backend, at 5 random positions inside the spread."""
    task, skill, _ = taught
    robot = task.robot
    kw = {"default": {}, "paper": dict(space="latent", limits=False),
          "joint QP with limits, daqp": dict(solver="daqp", space="joint", constraints=[JointLimits(robot)])}[controller]
    rng = np.random.default_rng(2026)
    for p in random_inside(task, rng, 5):
        res = outcome(reproduce(skill, robot, grasp_points(task.scene, p, robot), **kw), task.scene, robot)
        assert max(res["grasp_distance"].values()) <= 0.01, (p, res)
        assert max(res["goal_distance"].values()) <= 0.01, (p, res)
        if controller != "paper":  # the paper's controller keeps no limits (limits ok checks the URDF's speeds too)
            assert res["limits_respected"]


def test_playback_holds_one_mesh_per_visual_geometry(taught, tmp_path):
    import umsgpack

    from pbdqp.viz import Playback

    task, skill, _ = taught
    robot = task.robot
    rep = reproduce(skill, robot, grasp_points(task.scene, task.scene["object"]["position"], robot))
    with Playback(robot) as pb:
        pb.add_scene(task.scene)
        pb.add(rep)
        page = pb.save_html(tmp_path / "page.html")
        n_visuals = len(pb.geom_model.geometryObjects)
    commands = [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'base64,([A-Za-z0-9+/=]+)"', page.read_text())]
    meshes = {}
    for c in commands:
        if c.get("type") == "set_object" and "/robot/" in c["path"]:
            obj = c["object"]
            kind = obj["object"]["type"]
            if kind == "_meshfile_object":
                assert obj["object"]["format"] in ("dae", "obj", "stl") and len(obj["object"]["data"]) > 1000
            else:
                assert obj["geometries"] and obj["geometries"][0]["type"] in ("_meshfile_geometry", "BoxGeometry", "CylinderGeometry",
                                                                                "SphereGeometry")
            meshes[c["path"]] = kind
    assert len(meshes) == n_visuals > 5


def test_a_skill_is_refused_by_another_robot(taught):
    task, skill, _ = taught
    robot = task.robot
    spec = task.scene["robot"]
    other_hands = ["panda_link8"] if robot.n_hands == 1 else ["right_hand_link", "left_hand_link"]
    other = Robot.from_urdf(spec["urdf"], joints=spec["joints"], hands=other_hands)  # same joints, other hands
    o = grasp_points(task.scene, task.scene["object"]["position"], robot)
    with pytest.raises(ValueError, match=r"made with another robot: hand frames"):
        reproduce(skill, other, o)
    with pytest.raises(ValueError, match="made with another robot"):
        task.demos.check_robot(other)
    with pytest.raises(ValueError, match="joints"):
        reproduce(skill, Robot.hoap2(), o[:6] if len(o) >= 6 else np.tile(o[:3], 2))


def test_a_skill_file_without_a_robot_record_is_checked_by_counts(tmp_path, hoap2):
    from pbdqp.util.npzio import load_npz, save_npz

    _, skill = learned("chess")
    path = skill.save(tmp_path / "skill.npz")
    arrays, meta = load_npz(path, "Skill", 1)
    meta.pop("robot", None)
    meta.get("demos_meta", {}).pop("robot", None)
    save_npz(tmp_path / "old.npz", arrays, meta)
    old = Skill.load(tmp_path / "old.npz")
    assert old.robot is None
    old.check_robot(hoap2)  # counts agree: accepted
    panda = Robot.from_urdf(PANDA_URDF, hands=["panda_hand_tcp"])
    with pytest.raises(ValueError, match="9 joints and 2 hands"):
        old.check_robot(panda)


def test_scene_robot_table(tmp_path):
    scene = load("panda_cube").scene
    robot = scene_robot(scene, tmp_path)
    assert robot.n_joints == 7 and robot.hand_names == ["panda_hand_tcp"]
    np.testing.assert_array_equal(robot.rest, scene["robot"]["rest"])
    assert scene_robot({"name": "x"}, tmp_path).identity()["name"] == "hoap2"  # no [robot]: HOAP-2
    with pytest.raises(ValueError, match=r"unknown \[robot\] entries \['hand'\]"):
        scene_robot({"name": "x", "robot": {"urdf": "a.urdf", "hand": ["a"]}}, tmp_path)
    with pytest.raises(ValueError, match="rest must have 7 values"):
        Robot.from_urdf(PANDA_URDF, joints=scene["robot"]["joints"], hands=["panda_hand_tcp"], rest=[0.0] * 6)
    with pytest.raises(ValueError, match="outside their limits"):
        Robot.from_urdf(PANDA_URDF, joints=scene["robot"]["joints"], hands=["panda_hand_tcp"], rest=[5.0] * 7)


def test_package_uris_resolve_in_order(tmp_path, monkeypatch):
    mine = tmp_path / "mine" / "robot_pkg" / "urdf"
    mine.mkdir(parents=True)
    (mine / "r.urdf").write_text("<robot/>")
    assert resolve("package://robot_pkg/urdf/r.urdf", [tmp_path / "mine"]) == mine / "r.urdf"
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "mine"))
    assert resolve("package://robot_pkg/urdf/r.urdf") == mine / "r.urdf"
    assert resolve(PANDA_URDF).is_file()  # an installed example-robot-data's share folder
    with pytest.raises(FileNotFoundError, match="folders searched: .*mine"):
        resolve("package://nowhere/x.urdf")


def test_teacher_defaults_and_refusals(tmp_path):
    panda = load("panda_cube")
    scene = dict(panda.scene)
    assert "panda_hand_tcp" not in scene.get("start", {})  # starts where the rest posture puts the hand
    demos = teach(scene, panda.robot, n=2)
    start = panda.robot.hands(panda.robot.rest)
    spread = np.array(scene["start"]["spread"])
    assert np.all(np.abs(demos.x[:, 0] - start) <= spread + 0.002)
    with pytest.raises(ValueError, match=r"mirroring needs a \[mirror\] table"):
        mirror_demos(demos, panda.robot, scene)

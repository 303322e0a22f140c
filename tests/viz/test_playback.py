"""Meshcat playback opened in a real headless Chromium, and the paper's figures (headless)."""

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from processes import python_env
from pbdqp import reproduce
from pbdqp.scenes import load
from pages import page_commands
from learned import learned


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def page(chess, hoap2, tmp_path_factory):
    from pbdqp.viz import Playback

    task, skill, rep = chess
    path = tmp_path_factory.mktemp("viz") / "playback.html"
    with Playback(hoap2) as pb:
        assert pb.url.startswith("http://127.0.0.1:")
        pb.add_scene(task.scene)
        pb.add(rep, demos=skill.demos, skill=skill, ellipsoid_steps=(40,))
        pb.save_html(path)
        proc = pb.vis.window.server_proc
    assert proc.poll() is not None  # the server is gone once the playback is closed
    return path


def screenshot(url, path, virtual_ms, profile):
    """Headless chromium's screenshot of ``url`` after ``virtual_ms`` of virtual time. A chromium
    that hangs (seen once in a suite on a heavily loaded machine: no screenshot after 120 s, where
    it takes 5-15 s) is stopped and started once more with a fresh profile; a second hang fails."""
    for attempt in range(2):
        cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
               "--disable-quic", f"--user-data-dir={profile}{'-again' if attempt else ''}", "--window-size=640,480",
               f"--virtual-time-budget={virtual_ms}", f"--screenshot={path}", url]
        try:
            subprocess.run(cmd, capture_output=True, timeout=120)
            break
        except subprocess.TimeoutExpired:
            if attempt:
                raise
    import matplotlib.image as mpimg

    return mpimg.imread(str(path))[:, :, :3]


def test_page_is_standalone_and_holds_the_animation(page, chess, hoap2):
    task, skill, rep = chess
    html = page.read_text()
    assert "MeshCat.Viewer" in html and len(html) > 500_000  # the viewer's JavaScript is inlined
    assert "<script src=" not in html  # nothing fetched from a CDN
    commands = page_commands(html)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    for name in ["reproduction/objects/0", "scene/table", "reproduction/ellipsoids/40/0"] + \
                [f"reproduction/{kind}/{k}" for kind in ("reproduced", "generalised") for k in range(2)] + \
                [f"reproduction/demos/{k}/{i}" for k in range(2) for i in range(skill.demos.n)]:
        assert "/meshcat/" + name in objects, name
    assert sum(p.startswith("/meshcat/robot/") for p in objects) == 13  # every box/cylinder/sphere of the URDF
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim["animations"]}
    assert "/meshcat/reproduction/objects/0" in tracks
    keys = tracks["/meshcat/reproduction/objects/0"][0]["keys"]
    assert len(keys) == len(rep.t)  # one key per step
    # the piece moves with the closed hand: its last position is where the hand released it
    from pbdqp.scenes.evaluate import object_path

    np.testing.assert_allclose(keys[-1]["value"], object_path(rep, 0)[-1] + [0, 0, 0.015], atol=1e-9)


def test_robot_visible_and_moving_in_headless_chromium(page, tmp_path):
    if CHROMIUM is None:
        if os.environ.get("PBDQP_CI"):  # .ci/run sets it: in CI a missing browser is a failure, not a skip
            pytest.fail("Debian's chromium is not installed, and CI must render the page")
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    early = screenshot(page.as_uri(), tmp_path / "early.png", 200, tmp_path / "p1")
    late = screenshot(page.as_uri(), tmp_path / "late.png", 3000, tmp_path / "p2")
    for img in (early, late):
        drawn = np.any(img < 0.9, axis=2)  # the background is white
        assert 0.03 < drawn.mean() < 0.9, drawn.mean()
    changed = np.any(np.abs(early - late) > 0.05, axis=2).mean()
    assert changed > 0.005, changed  # the robot moved between the two animation times


def test_no_server_left_after_the_program_ends(tmp_path):
    script = textwrap.dedent("""
        from pbdqp import Robot
        from pbdqp.viz import Playback
        pb = Playback(Robot.hoap2())   # never closed by the program
        print(pb.vis.window.server_proc.pid)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=python_env())
    pid = int(proc.stdout.strip().splitlines()[-1])
    assert not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z"


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, ended but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        found.append(int(entry))
            except (FileNotFoundError, ProcessLookupError):
                pass
    return found


@pytest.mark.parametrize("task", ["chess", "chess_goal"])  # chess_goal: its frames at their scene poses
def test_view_serves_live_and_stops_cleanly(task):
    """The page is served while the command runs; its meshcat server (a child process) ends with it.
    The server is followed by its process, not its port: another test's server may take the port
    as soon as it is free (the tests run in parallel)."""
    import time
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-m", "pbdqp", "view", task], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=python_env())
    try:
        line = proc.stdout.readline()
        url = line.split(": ", 1)[1].split()[0]
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
        servers = children(proc.pid)
        assert servers, "the meshcat server runs as a child process of the command"
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    deadline = time.monotonic() + 10
    while any(alive(pid) for pid in servers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(pid) for pid in servers)  # the meshcat server went away with the command


def test_task_frames_are_drawn_as_axes_and_the_turned_object_turns(hoap2, tmp_path):
    from pbdqp.learning.frames import yaw_transform
    from pbdqp.viz import Playback

    task, skill = learned("chess_goal")
    frames = {"object": yaw_transform([0.12, -0.08, -0.05], 0.3), "goal": yaw_transform([0.19, -0.07, -0.05], -0.2)}
    rep = reproduce(skill, hoap2, None, space="joint", frames=frames)
    with Playback(hoap2) as pb:
        pb.add_scene(task.scene)
        pb.add(rep)
        html = pb.save_html(tmp_path / "frames.html").read_text()
    commands = page_commands(html)
    placed = {c["path"]: c["matrix"] for c in commands if c["type"] == "set_transform"}
    for name, T in frames.items():
        path = f"/meshcat/reproduction/frames/{name}"
        assert any(c["type"] == "set_object" and c["path"] == path for c in commands), name
        np.testing.assert_allclose(np.reshape(placed[path], (4, 4)).T, T, atol=1e-6)  # meshcat stores column-major
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim["animations"]}
    quaternion = [t for t in tracks["/meshcat/reproduction/objects/0"] if t["name"] == ".quaternion"][0]["keys"][0]["value"]
    np.testing.assert_allclose(quaternion, [0.0, 0.0, np.sin(0.15), np.cos(0.15)], atol=1e-6)  # the box turned by 0.3 rad


def test_hands_held_in_orientation_show_their_axes(tmp_path):
    """The gripper of panda_down is drawn as a triad that moves with the hand: its animation track at
    every frame is the pinocchio pose of the hand frame (position and quaternion)."""
    pytest.importorskip("cmeel", reason="example-robot-data is not installed")
    from scipy.spatial.transform import Rotation

    from pbdqp.viz import Playback

    task, skill = learned("panda_down")
    robot = task.robot
    rep = reproduce(skill, robot, [0.52, 0.02, 0.10])
    with Playback(robot) as pb:
        pb.add_scene(task.scene)
        pb.add(rep)
        html = pb.save_html(tmp_path / "pose.html").read_text()
    commands = page_commands(html)
    path = "/meshcat/reproduction/hand_axes/panda_hand_tcp"
    assert any(c["type"] == "set_object" and c["path"] == path for c in commands)
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {t["name"]: t["keys"] for a in anim["animations"] if a["path"] == path for t in a["clip"]["tracks"]}
    for i in (0, len(rep.t) // 2, len(rep.t) - 1):
        p, R, _, _ = robot.hand_poses(rep.theta[i])
        np.testing.assert_allclose(tracks[".position"][i]["value"], p, atol=1e-6)
        q = Rotation.from_matrix(R[0]).as_quat()  # (x, y, z, w), as meshcat's
        got = np.array(tracks[".quaternion"][i]["value"])
        assert min(np.abs(got - q).max(), np.abs(got + q).max()) <= 1e-6


def test_a_scenes_obstacles_are_drawn_where_they_stand(hoap2, tmp_path):
    """Each [[obstacles]] entry becomes a box, ball or capsule at its pose in the page."""
    from pbdqp.viz import Playback

    scene = dict(load("chess").scene)
    scene["obstacles"] = [{"shape": "box", "position": [0.1, -0.1, 0.0], "size": [0.1, 0.02, 0.05], "yaw": 0.4},
                          {"shape": "capsule", "start": [0.0, 0.0, 0.0], "end": [0.0, 0.0, 0.2], "radius": 0.01}]
    with Playback(hoap2) as pb:
        pb.add_scene(scene)
        html = pb.save_html(tmp_path / "obstacles.html").read_text()
    commands = page_commands(html)
    placed = {c["path"]: np.reshape(c["matrix"], (4, 4)).T for c in commands if c["type"] == "set_transform"}
    box = [c for c in commands if c["type"] == "set_object" and c["path"] == "/meshcat/scene/obstacles/0"]
    assert box and box[0]["object"]["geometries"][0]["type"] == "BoxGeometry"
    np.testing.assert_allclose(placed["/meshcat/scene/obstacles/0"][:3, 3], [0.1, -0.1, 0.0])
    np.testing.assert_allclose(placed["/meshcat/scene/obstacles/0"][:2, 0], [np.cos(0.4), np.sin(0.4)], atol=1e-6)
    assert any(c["type"] == "set_object" and c["path"] == "/meshcat/scene/obstacles/1/body" for c in commands)
    np.testing.assert_allclose(placed["/meshcat/scene/obstacles/1"][:3, 3], [0.0, 0.0, 0.1])


def test_visuals_read_once_per_urdf_each_playback_its_own_copy(tmp_path):
    """Robots built again from one URDF file get the same visual geometry (placements, shapes) in
    every Playback, each its own copy (a placement moved in one is not moved in the other); the
    file changed on disk is read again."""
    from pbdqp import Robot
    from pbdqp.viz import Playback

    urdf = tmp_path / "hoap2.urdf"
    shutil.copy(Path(load("chess").robot.urdf_path), urdf)
    rest = [0.0, np.pi / 2, -0.15, 0.0, -0.3, np.pi / 2, 0.15, 0.0, -0.3]
    with Playback(Robot.from_urdf(urdf, rest=rest)) as first, Playback(Robot.from_urdf(urdf, rest=rest)) as second:
        a, b = first.geom_model, second.geom_model
        assert a.ngeoms == b.ngeoms == 13
        for ga, gb in zip(a.geometryObjects, b.geometryObjects):
            np.testing.assert_array_equal(ga.placement.homogeneous, gb.placement.homogeneous)
        moved = a.geometryObjects[0].placement
        moved.translation = np.array([1.0, 2.0, 3.0])
        a.geometryObjects[0].placement = moved
        np.testing.assert_allclose(b.geometryObjects[0].placement.translation, [-0.02, 0.0, -0.04])
    text = urdf.read_text().replace('<origin xyz="-0.02 0 -0.04" rpy="0 0 0"/>', '<origin xyz="-0.02 0 -0.05" rpy="0 0 0"/>', 1)
    urdf.write_text(text)
    os.utime(urdf, ns=(urdf.stat().st_atime_ns, urdf.stat().st_mtime_ns + 10**9))  # a later mtime, whatever the clock's grain
    with Playback(Robot.from_urdf(urdf, rest=rest)) as third:
        np.testing.assert_allclose(third.geom_model.geometryObjects[0].placement.translation, [-0.02, 0.0, -0.05])

"""Round trips through every format, written with rosbags' own writers: the DemoSet comes back."""

import subprocess
import sys

import numpy as np
import pytest
from processes import python_env

from pbdqp.recordings import import_recordings, read_one, read_recording, write_recording
from pbdqp.recordings.readers import READERS, reader_for
from pbdqp.scenes import load

FORMATS = [("rosbag1", ".bag"), ("rosbag2", ""), ("rosbag2-mcap", ""), ("mcap", ".mcap"), ("csv", ".csv")]


def write_task(task_name, folder, fmt, suffix, rng):
    """The shipped task's demonstrations as recordings: joints shuffled and prefixed, an extra
    joint, each hand's gripper as a Bool topic and the object as a PoseStamped topic, beside an
    unrelated topic."""
    task = load(task_name)
    d, robot = task.demos, task.robot
    files = []
    for k in range(d.n):
        order = rng.permutation(robot.n_joints)
        names = ["robot/" + robot.joint_names[j] for j in order] + ["head_pan"]
        positions = np.column_stack([d.theta[k][:, order], np.linspace(0, 1, d.T)])
        kw = {}
        if fmt != "csv":
            kw["signals"] = {f"/gripper_{h}": (d.t, d.h[k][:, i], "bool") for i, h in enumerate(robot.hand_names)}
            kw["signals"]["/battery"] = (d.t[::10], np.full(len(d.t[::10]), 24.0), "float64")
            kw["poses"] = {f"/object_{h}": (d.t, np.tile(d.objects[k][3 * i: 3 * i + 3], (d.T, 1)))
                           for i, h in enumerate(robot.hand_names)}
        files.append(write_recording(folder / f"{task_name}_{k}{suffix}", d.t, positions, names, format=fmt, **kw))
    return task, files


@pytest.mark.parametrize("fmt, suffix", FORMATS)
@pytest.mark.parametrize("task_name", ["chess", "bucket"])
def test_round_trip_gives_back_the_demonstrations(tmp_path, fmt, suffix, task_name, rng):
    task, files = write_task(task_name, tmp_path, fmt, suffix, rng)
    d, robot = task.demos, task.robot
    assert {reader_for(f).NAME for f in files} == {"mcap" if fmt == "mcap" else fmt.split("-")[0]}
    if fmt == "csv":
        grippers, objects = (), list(d.objects[0])  # a CSV holds only joints: fixed objects, hands open
    else:
        grippers = [f"/gripper_{h}" for h in robot.hand_names]
        objects = [f"/object_{h}" for h in robot.hand_names]
    result = import_recordings(task_name, files, robot, grippers=grippers, objects=objects, trim=False, write=False,
                               workers=1)
    # θ at the recorded samples: exactly what was written (before any resampling)
    for k, rec in enumerate(result.recordings):
        np.testing.assert_allclose(rec.theta, d.theta[k], atol=1e-9, rtol=0)
    # resampled to the same T over the same duration: stamps are whole nanoseconds, so 1e-8
    np.testing.assert_allclose(result.demos.theta, d.theta, atol=1e-8, rtol=0)
    np.testing.assert_allclose(result.demos.t, d.t, atol=1e-8)
    np.testing.assert_allclose(result.demos.x, d.x, atol=1e-8)
    if fmt != "csv":
        np.testing.assert_array_equal(result.demos.h, d.h)
        np.testing.assert_allclose(result.demos.objects, d.objects, atol=1e-12)
    result.demos.check_robot(robot)


def test_header_stamps_win_over_receive_times_and_receive_times_stand_in(tmp_path, panda):
    t = np.linspace(0, 2, 201)
    theta = np.tile(panda.rest, (len(t), 1)) + np.outer(np.sin(t), np.ones(panda.n_joints)) * 0.1
    stamped = write_recording(tmp_path / "stamped.bag", t, theta, panda.joint_names, receive_delay=0.5)
    bare = write_recording(tmp_path / "bare.bag", t, theta, panda.joint_names, header_stamps=False, receive_delay=0.5)
    other = write_recording(tmp_path / "other.bag", t, theta, panda.joint_names, receive_delay=0.5,
                            signals={"/button": (t + 0.5, np.ones(len(t)), "bool")})  # no header: receive time
    for path in (stamped, bare):
        js = read_recording(path).streams["/joint_states"]
        np.testing.assert_allclose(np.diff(js.t), np.diff(t), atol=1e-9)
    rec = read_recording(other)
    # the joint states carry header stamps t; the Bool has none and is taken at its receive time t + 1 s:
    # both on the same clock, 1 s apart
    np.testing.assert_allclose(rec.streams["/button"].t - rec.streams["/joint_states"].t, 1.0, atol=1e-9)


def test_irregular_repeated_and_out_of_order_stamps(tmp_path, panda, rng):
    t = np.sort(rng.uniform(0, 3, 900))
    t[0], t[-1] = 0.0, 3.0
    theta = panda.rest + np.outer(0.2 * np.sin(t), np.ones(panda.n_joints))
    t_written, th_written = t.copy(), theta.copy()
    t_written[[100, 101]] = t_written[[101, 100]]  # swapped on the wire
    th_written[[100, 101]] = th_written[[101, 100]]
    t_written[500] = t_written[499]  # a repeated stamp: the later sample stays
    path = write_recording(tmp_path / "rough.bag", t_written, th_written, panda.joint_names)
    rec = read_one(path, panda, trim=False)
    assert "1 out-of-order stamps sorted" in rec.notes and "1 repeated stamps dropped" in rec.notes
    # the two samples stamped t[499]: the one written last (θ[500]) stays, at time t[499]
    np.testing.assert_allclose(rec.t, np.delete(t, 500) - t[0], atol=1e-9)
    np.testing.assert_allclose(rec.theta, np.delete(theta, 499, axis=0), atol=1e-12)


def test_finger_joint_gripper_tf_object_and_a_folder_argument(tmp_path, panda):
    t = np.linspace(0, 3, 301)
    s = np.clip(t / 3, 0, 1)
    theta = panda.rest + np.outer(0.3 * s, np.ones(panda.n_joints))
    width = np.where((t > 1.0) & (t < 2.0), 0.01, 0.04)
    cube = np.array([0.5, 0.1, 0.1])
    folder = tmp_path / "demos"
    folder.mkdir()
    for k in range(2):
        table = np.tile(np.r_[cube + [0, 0.05 * k, 0], 0, 0, 0, 1], (len(t), 1))
        # the cube on a table frame 0.2 m up: the tf chain is composed
        write_recording(folder / f"d{k}.bag", t, np.column_stack([theta + 0.01 * k, width]),
                        panda.joint_names + ["panda_finger_joint1"],
                        tf={"table": ("base", t, np.tile([0, 0, 0.2, 0, 0, 0, 1], (len(t), 1))),
                            "cube": ("table", t, table - [0, 0, 0.2, 0, 0, 0, 0])})
    result = import_recordings("pick", [folder], panda, objects="tf:cube", grippers=["panda_finger_joint1<0.02"],
                               trim=False, write=False)
    np.testing.assert_allclose(result.demos.objects, [cube, cube + [0, 0.05, 0]], atol=1e-9)
    closed = result.demos.h[0, :, 0]
    assert closed.max() == 1 and closed[0] == 0 and closed[-1] == 0
    assert list(READERS) == ["rosbag1", "rosbag2", "mcap", "csv"]


SPAWNED_SCRIPT = """
import sys
from pathlib import Path

import numpy as np

from pbdqp.recordings import import_recordings, importer, write_recording
from pbdqp.scenes import load


class Counted(importer.ProcessPoolExecutor):
    submitted = 0

    def submit(self, *args, **kwargs):
        Counted.submitted += 1
        return super().submit(*args, **kwargs)


if __name__ == "__main__":
    panda, folder = load("panda_cube").robot, Path(sys.argv[1])
    t = np.linspace(0, 3, 301)
    files = [write_recording(folder / f"d{k}.bag", t, panda.rest + np.outer(np.clip((t - 1) / 1.5, 0, 1), 0.1 + 0.02 * k *
                                                                           np.ones(panda.n_joints)), panda.joint_names)
             for k in range(4)]
    here = import_recordings("x", files, panda, write=False, workers=1)
    importer.SPAWN_FILES, importer.ProcessPoolExecutor = 1, Counted
    spawned = import_recordings("x", files, panda, write=False, workers=2)
    assert Counted.submitted == 4, Counted.submitted  # every file went to the spawned workers (a fallback would warn)
    np.testing.assert_array_equal(spawned.demos.theta, here.demos.theta)
    assert [r.trim for r in spawned.recordings] == [r.trim for r in here.recordings]
    print("spawned readers agree")
"""


def test_spawned_readers_give_what_one_process_reads(tmp_path):
    """A user's script (spawned readers re-import its main module): run as one, in its own process."""
    script = tmp_path / "spawned.py"
    script.write_text(SPAWNED_SCRIPT)
    done = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", str(script), str(tmp_path)], env=python_env(),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and "spawned readers agree" in done.stdout, done.stderr[-3000:]

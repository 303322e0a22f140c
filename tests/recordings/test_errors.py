"""Bad recordings: a one-line error naming the file, nothing written."""


import numpy as np
import pytest

from commands import run_cli
from pbdqp.recordings import RecordingError, import_recordings, write_recording


def reach(panda, k=0):
    t = np.linspace(0, 4, 401)
    s = np.clip((t - 1) / 2, 0, 1)
    return t, panda.rest + np.outer(s * s * (3 - 2 * s), 0.2 + 0.05 * k * np.ones(panda.n_joints))


def good(folder, panda, n=2, fmt=".bag"):
    files = []
    for k in range(n):
        t, theta = reach(panda, k)
        files.append(write_recording(folder / f"good{k}{fmt}", t, theta, panda.joint_names,
                                     signals={"/button": (t, np.zeros(len(t)), "bool")} if fmt == ".bag" else None))
    return files


def cli(*args, cwd):
    return run_cli("import", *args, cwd=cwd)  # in this process (tests/commands.py)


def cases(tmp_path, panda):
    t, theta = reach(panda)
    empty = tmp_path / "empty.bag"
    empty.write_bytes(b"")
    full = write_recording(tmp_path / "full.bag", t, theta, panda.joint_names)
    truncated = tmp_path / "truncated.bag"
    truncated.write_bytes(full.read_bytes()[: len(full.read_bytes()) // 2])
    nan = theta.copy()
    nan[150, 2] = np.nan
    write_recording(tmp_path / "nan.bag", t, nan, panda.joint_names)
    write_recording(tmp_path / "short.csv", t, theta[:, :5], panda.joint_names[:5])
    nan_csv = tmp_path / "nan.csv"
    write_recording(nan_csv, t, nan, panda.joint_names)
    return [
        (["--topic", "/arm/joint_states"], ["full.bag"], r"full\.bag: no topic /arm/joint_states; its topics: /joint_states"),
        (["--topic", "/button"], ["good0.bag"], r"good0\.bag: topic /button is a std_msgs/msg/Bool, not a sensor_msgs/JointState"),
        ([], ["empty.bag"], r"empty\.bag: cannot read it"),
        ([], ["truncated.bag"], r"truncated\.bag: cannot read"),
        ([], ["short.csv"], r"short\.csv: the robot's joint 'panda_joint6' is not in the recording, which has"),
        ([], ["nan.bag"], r"nan\.bag: a NaN or infinite sample at t = 1\.500 s"),
        ([], ["nan.csv"], r"nan\.csv: a NaN or infinite sample at t = 1\.500 s"),
        (["--object", "/cube"], ["full.bag"], r"full\.bag: the object topic /cube is not in the recording; its topics"),
        (["--drop", "good1.bag"], [], r"fewer than two usable recordings"),
    ]


def test_bad_recordings_are_refused_by_name_and_nothing_is_written(tmp_path, panda):
    good(tmp_path, panda)
    for args, files, message in cases(tmp_path, panda):
        options = dict(zip(args[::2], args[1::2]))
        kw = {"topic": options.get("--topic"), "objects": options.get("--object", "end"),
              "drop": [options["--drop"]] if "--drop" in options else []}
        partners = ["good0.bag", "good1.bag"] if "--drop" in options else ["good1.bag"]
        with pytest.raises(RecordingError, match=message):
            import_recordings("bad", [tmp_path / f for f in files + partners], panda, tasks=tmp_path / "tasks", workers=1, **kw)
        assert not (tmp_path / "tasks").exists()


def test_the_command_line_says_it_in_one_line(tmp_path, panda):
    good(tmp_path, panda)
    cases(tmp_path, panda)
    urdf = str(panda.urdf_path)
    base = ["--robot", urdf, "--hands", "panda_hand_tcp", "--joints", ",".join(panda.joint_names), "--tasks", "tasks"]
    for extra, files, words in [(["--topic", "/arm/joint_states"], ["full.bag", "good0.bag"], "no topic /arm/joint_states"),
                                ([], ["nan.bag", "good0.bag"], "nan.bag: a NaN or infinite sample"),
                                ([], ["empty.bag", "good0.bag"], "empty.bag: cannot read it"),
                                (["--drop", "good1.bag"], ["good0.bag", "good1.bag"], "fewer than two usable"),
                                (["--drop", "nothere.bag"], ["good0.bag", "good1.bag"], "--drop nothere.bag: not among")]:
        proc = cli("bad", *files, *base, *extra, cwd=tmp_path)
        assert proc.returncode == 2, proc.stdout
        lines = proc.stderr.strip().splitlines()
        assert words in lines[-1] and "Traceback" not in proc.stderr, proc.stderr
        assert not (tmp_path / "tasks" / "bad").exists()


def test_several_joint_state_topics_need_a_topic(tmp_path, panda):
    t, theta = reach(panda)
    path = tmp_path / "two.bag"
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    JS, H, Time = (store.types[n] for n in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    with Writer(path) as w:
        cons = [w.add_connection(topic, JS.__msgtype__, typestore=store) for topic in ("/a/joint_states", "/b/joint_states")]
        for k, ti in enumerate(t):
            ns = 10**18 + int(ti * 1e9)
            msg = JS(header=H(seq=k, stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""), name=panda.joint_names,
                     position=theta[k], velocity=np.zeros(0), effort=np.zeros(0))
            for c in cons:
                w.write(c, ns, store.serialize_ros1(msg, JS.__msgtype__))
    with pytest.raises(RecordingError, match=r"two\.bag: several sensor_msgs/JointState topics \(/a/joint_states, "
                                             r"/b/joint_states\); name one with --topic"):
        import_recordings("x", [path] + good(tmp_path, panda, n=1), panda, write=False)
    import shutil

    shutil.copy(path, tmp_path / "three.bag")
    result = import_recordings("x", [path, tmp_path / "three.bag"], panda, topic="/b/joint_states", write=False)
    assert result.recordings[0].samples == len(t)

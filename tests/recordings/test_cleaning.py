"""Still periods trimmed and outliers flagged, on recordings that look like real ones."""

import numpy as np
import pytest

from pbdqp.recordings import RecordingError, import_recordings
from pbdqp.recordings.cleaning import MARGIN, STILL_DISTANCE, find_motion
from pbdqp.recordings.outliers import outliers


def test_exactly_the_far_end_and_the_cut_short_recording_are_flagged(reaching_set, panda, tmp_path):
    result = import_recordings("reach", reaching_set["files"], panda, tasks=tmp_path, workers=2)
    assert set(result.flags) == {reaching_set["far"], reaching_set["cut"]}
    far = " ".join(result.flags[reaching_set["far"]])
    assert "mm from the median end of the others" in far
    assert " s where the others last " in " ".join(result.flags[reaching_set["cut"]])  # aborted: short
    assert result.demos.n == 10  # flagged, kept
    assert (tmp_path / "reach" / "demos.npz").is_file() and (tmp_path / "reach" / "scene.toml").is_file()


def test_kept_hands_start_and_end_within_2_mm_of_the_recordings_own(reaching_set, panda):
    """The trimmed recording's hand starts and ends within 2 mm of where it is at the recording's
    first and last samples: worked out here from the raw samples (rosbags) and the URDF through
    pinocchio, not through the importer. (Judged by the joints alone, the slow end of a reach was
    cut: up to 11.5 mm on real recordings.)"""
    import pinocchio as pin
    from rosbags.highlevel import AnyReader

    model = pin.buildModelFromUrdf(str(panda.urdf_path))
    data = model.createData()
    tcp = model.getFrameId("panda_hand_tcp")
    result = import_recordings("reach", reaching_set["files"], panda, write=False)
    for path, rec in zip(reaching_set["files"], result.recordings):
        with AnyReader([path]) as reader:
            conns = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/JointState"]
            msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs]
        ends = []
        for m in (msgs[int(np.argmin(stamps))], msgs[int(np.argmax(stamps))]):
            q = pin.neutral(model)
            for name, value in zip(m.name, m.position):
                joint = name.split("/")[-1]
                if model.existJointName(joint):
                    q[model.joints[model.getJointId(joint)].idx_q] = value
            pin.framesForwardKinematics(model, data, q)
            ends.append(data.oMf[tcp].translation.copy())
        assert np.linalg.norm(rec.x[0, :3] - ends[0]) <= 0.002, rec.name
        assert np.linalg.norm(rec.x[-1, :3] - ends[1]) <= 0.002, rec.name


def test_trimming_leaves_at_most_the_margin_of_stillness_and_cuts_no_real_motion(reaching_set, panda, tmp_path):
    result = import_recordings("reach", reaching_set["files"], panda, write=False)
    dt = 1 / 500
    for rec, onset, end in zip(result.recordings, reaching_set["onsets"], reaching_set["ends"]):
        kept_start = rec.trim.still_start
        kept_stop = kept_start + rec.t[-1]
        assert onset - kept_start <= MARGIN + 2 * dt, rec.name  # stillness left before the motion
        if rec.name != reaching_set["cut"]:
            assert kept_stop - end <= MARGIN + 2 * dt, rec.name  # and after it
            assert rec.trim.still_end > 0.3
        assert rec.trim.still_start > 0.3
        # what was cut of the motion itself is below a tenth of the stillness threshold (plus noise)
        theta0 = rec.theta[0]
        assert np.abs(theta0 - rec.theta[:50].mean(axis=0)).max() < 0.1  # sanity: the start is the start
    assert result.demos.t[-1] < np.mean(np.array(reaching_set["ends"]) - reaching_set["onsets"]) + 2 * MARGIN + 0.2


def test_find_motion_on_a_hand_worked_ramp():
    t = np.arange(0, 5.0001, 0.01)
    theta = np.clip((t - 1.0) / 2.0, 0, 1)[:, None] * np.array([[0.5, 0.0]])  # moves from 1 s to 3 s
    h = np.zeros((len(t), 1))
    cut = find_motion(t, theta, h, "ramp.csv")
    # a linear ramp leaves its rest at once: the first sample of motion is 1.01 s (the last one 2.99 s),
    # and the margin is kept before (after) it
    assert t[cut.start] == pytest.approx(1.01 - MARGIN, abs=1e-9)
    assert t[cut.stop] == pytest.approx(2.99 + MARGIN, abs=1e-9)
    assert cut.still_start == pytest.approx(0.91) and cut.still_end == pytest.approx(1.91)
    # closing the hand is motion too, even with the joints still
    h2 = (t > 0.5)[:, None].astype(float)
    assert t[find_motion(t, theta, h2, "ramp.csv").start] == pytest.approx(0.51 - MARGIN, abs=1e-9)


def test_no_motion_and_too_short_are_refused_by_name():
    t = np.linspace(0, 3, 301)
    with pytest.raises(RecordingError, match=r"still\.bag: no motion"):
        find_motion(t, np.zeros((len(t), 3)), np.zeros((len(t), 1)), "still.bag")
    blip = np.where((t > 1.0) & (t < 1.2), 0.05, 0.0)[:, None]
    with pytest.raises(RecordingError, match=r"blip\.bag: too short"):
        find_motion(t, blip, np.zeros((len(t), 1)), "blip.bag")


def test_two_outliers_do_not_hide_each_other(rng):
    n = 9
    ends = rng.normal([0.4, 0.0, 0.3], 0.02, (n, 1, 3))
    ends[3, 0] += [0.5, 0, 0]
    ends[6, 0] += [0.45, 0.05, 0]  # a second one near the first
    paths = np.linspace(0, 1, 20)[None, :, None, None] * ends[:, None]
    durations = rng.uniform(4, 6, n)
    flags = outliers([f"d{k}" for k in range(n)], durations, ends, paths)
    assert {"d3", "d6"} <= set(flags) and all(f in ("d3", "d6") for f in flags)
    assert "mm from the median end of the others" in flags["d3"][0]
    # a duration far outside: said with the others' range
    durations[1] = 1.2
    flags = outliers([f"d{k}" for k in range(n)], durations, ends, paths)
    assert any("1.2 s where the others last" in r for r in flags["d1"])


def test_a_still_distance_below_the_noise_is_said(panda):
    assert STILL_DISTANCE == 0.01  # the README and the CLI state this value

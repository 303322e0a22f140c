"""Recordings that look like real kinesthetic ones, for tests, benchmarks and trying ``pbdqp import``.

A person moves the arm from a start posture to an end posture (a minimum-jerk path in joint space:
a reach whose target is where it ends) after holding it still for a while, and holds it still again
afterwards. The recorder runs at ``rate`` Hz with timing jitter, now and then a repeated or
out-of-order stamp, encoder noise, joints of the fingers beside the arm's (named with a prefix),
and other topics beside the joint states (the end effector's pose, tf, a gripper button).
Optionally one demonstration ends far from the others and one is cut short.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .writers import write_recording


def minimum_jerk(s):
    """The minimum-jerk profile 10 s³ − 15 s⁴ + 6 s⁵ of s ∈ [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def reach_postures(robot, rng, n: int, start_spread: float = 0.1, end_spread: float = 0.2) -> tuple:
    """(starts (n, n_joints), ends (n, n_joints)) radians around the robot's rest posture, inside its limits."""
    starts = robot.clip(robot.rest + rng.uniform(-start_spread, start_spread, (n, robot.n_joints)))
    ends = robot.clip(robot.rest + rng.uniform(-end_spread, end_spread, (n, robot.n_joints)))
    return starts, ends


def recording_samples(rng, start, end, *, duration: float, still: tuple, rate: float = 500.0,
                      jitter: float = 2e-4, noise: float = 2e-4, cut: float | None = None):
    """One recording's times (L,) and joint positions (L, n_joints) (see the module docstring).

    ``still`` = (seconds before, seconds after) the motion; ``cut`` ∈ (0, 1): the recording stops
    at that fraction of the motion (an aborted attempt). Returns (t, theta, onset, end) with the
    true onset and end of the motion in seconds.
    """
    before, after = still
    total = before + duration + (after if cut is None else 0.0)
    if cut is not None:
        total = before + cut * duration
    L = int(total * rate) + 1
    t = np.arange(L) / rate + rng.normal(0, jitter, L)
    t[0] = 0.0
    s = minimum_jerk((t - before) / duration)
    theta = start + s[:, None] * (end - start) + rng.normal(0, noise, (L, len(start)))
    # a recorder's blemishes: a few repeated and swapped stamps
    for k in rng.choice(np.arange(2, L - 2), size=3, replace=False):
        t[k] = t[k - 1]
    k = int(rng.integers(2, L - 2))
    t[k], t[k + 1] = t[k + 1], t[k]
    return t, theta, before, before + duration


def write_reaching_set(folder, robot, n: int = 10, *, seed: int = 0, fmt: str = "rosbag1", far_end: bool = True,
                       cut_short: bool = True, extra_topics: bool = True, rate: float = 500.0,
                       durations=(3.5, 5.5), still=(0.5, 2.0)) -> dict:
    """Write ``n`` reaching recordings of ``robot`` into ``folder``.

    Returns
    -------
    dict with ``files`` (paths), ``onsets`` and ``ends`` (true seconds of each motion), ``far``
    and ``cut`` (the names of the outliers, or None), ``targets`` (n, 3) the hand's true end points.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    starts, ends = reach_postures(robot, rng, n)
    far = cut = None
    if far_end:
        far = n - 2
        ends[far] = robot.clip(ends[far] + np.r_[1.6, 0.5, 0.0, 0.8, np.zeros(robot.n_joints - 4)])
    if cut_short:
        cut = n - 1
    suffix = {"rosbag1": ".bag", "mcap": ".mcap", "csv": ".csv"}.get(fmt, "")
    out = {"files": [], "onsets": [], "ends": [], "far": None, "cut": None, "targets": []}
    names = ["arm/" + j for j in robot.joint_names] + ["arm/finger_joint1", "arm/finger_joint2"]
    for k in range(n):
        duration = rng.uniform(*durations)
        pause = (rng.uniform(*still), rng.uniform(*still))
        t, theta, onset, stop = recording_samples(rng, starts[k], ends[k], duration=duration, still=pause, rate=rate,
                                                  cut=0.45 if k == cut else None)
        positions = np.column_stack([theta[:, ::-1], np.full((len(t), 2), 0.04)])
        path = folder / f"demo_{k:02d}{suffix}"
        kw = {}
        if extra_topics and fmt != "csv":
            coarse = np.arange(0, t.max(), 0.01)
            hand = robot.hands(robot.clip(np.array([np.interp(coarse, np.sort(t), theta[np.argsort(t, kind='stable'), j])
                                                    for j in range(robot.n_joints)]).T))[:, :3]
            kw = dict(poses={"/ee_pose": (coarse, hand)}, tf={"ee": ("base", coarse, hand)},
                      signals={"/teach_button": (coarse[::10], np.ones(len(coarse[::10])), "bool")})
        write_recording(path, t, positions, list(reversed(names[:robot.n_joints])) + names[robot.n_joints:], format=fmt,
                        **kw)
        out["files"].append(path)
        out["onsets"].append(onset)
        out["ends"].append(stop)
        out["targets"].append(robot.hands(ends[k])[:3])
        if k == far:
            out["far"] = path.name
        if k == cut:
            out["cut"] = path.name
    out["targets"] = np.array(out["targets"])
    return out

"""The compiled rollout with the robot's velocity and acceleration limits beside joint limits alone.

Same skill, same contexts, same start postures, same warm-up, side by side in one run: the
compiled rollout (pbdqp.reproduce_batch, numba, contexts over the cores; and pbdqp.reproduce, one
context) with JointLimits only and with the default limits=True (JointLimits + the URDF's
VelocityLimits + AccelerationLimits, full speed in 0.2 s). Tasks: HOAP-2 chess (its 6 rad/s
limits never bind) and a Panda reach learned from 8 written recordings, started 0.3 rad away from
the learned posture in every joint (the limits bind while the arm joins the skill). The two limit
sets are timed in alternating rounds (15 rounds; a batch call, or five single calls, of each per
round, after a warm-up call), so their ratio shares the machine's state; medians and p90 per call.

Run: python benchmarks/limits.py
"""

from __future__ import annotations

from functools import partial
import tempfile
import warnings
from pathlib import Path

import numpy as np

from _common import machine, paired_times, table
from pbdqp import learn, reproduce, reproduce_batch
from pbdqp.qp import JointLimits
from pbdqp.recordings.importer import import_recordings
from pbdqp.recordings.synthetic import write_reaching_set
from pbdqp.scenes import grasp_points, load

B = 256


def chess():
    task = load("chess")
    robot = task.robot
    centre = np.array(task.scene["object"]["position"], float)
    rng = np.random.default_rng(1)
    O = np.array([grasp_points(task.scene, p, robot) for p in centre + rng.uniform(-0.03, 0.03, (B, 3)) * [1, 1, 0]])
    return "chess (HOAP-2), learned start", robot, learn(task.demos), O, None


def reach():
    robot = load("panda_cube").robot
    with tempfile.TemporaryDirectory() as folder:
        write_reaching_set(Path(folder), robot, n=8, seed=11, fmt="csv", far_end=False, cut_short=False, extra_topics=False)
        demos = import_recordings("reach", sorted(Path(folder).glob("*.csv")), robot, write=False).demos
    skill = learn(demos)
    rng = np.random.default_rng(2)
    O = demos.objects[:, :3].mean(axis=0) + rng.uniform(-0.05, 0.05, (B, 3))
    start = reproduce(skill, robot, O[0], limits=False).theta[0]
    away = np.clip(start + 0.3 * np.where(np.arange(robot.n_joints) % 2 == 0, 1.0, -1.0), robot.lower + 0.05, robot.upper - 0.05)
    return "recorded reach (Panda), start 0.3 rad away", robot, skill, O, away


def main():
    warnings.simplefilter("ignore")  # the far start is said to be outside the demonstrations: expected
    rows, ratios = [], []
    for make in (chess, reach):
        label, robot, skill, O, theta0 = make()
        runs = {"joint limits only": dict(constraints=[JointLimits(robot)], limits=False),
                "limits=True (joint, velocity, acceleration)": dict(limits=True)}
        speeds, batches, ones = {}, {}, {}
        for name, kw in runs.items():
            batch = reproduce_batch(skill, robot, O, space="joint", theta0=theta0, engine="numba", **kw)  # warm-up
            speeds[name] = float((np.abs(np.diff(batch.theta, axis=1)) / np.diff(batch.t)[:, None] / robot.max_velocity).max())
            batches[name] = partial(reproduce_batch, skill, robot, O, space="joint", theta0=theta0, engine="numba", **kw)
            ones[name] = partial(reproduce, skill, robot, O[0], space="joint", theta0=theta0, **kw)
        # the two limit sets in alternating rounds (the batches, then the single calls): their ratio shares the machine's state
        times = {**{(name, "batch"): t for name, t in paired_times(batches, rounds=15, calls=2).items()},
                 **{(name, "one"): t for name, t in paired_times(ones, rounds=15, calls=6).items()}}
        for name in runs:
            speed = speeds[name]
            for what in ("batch", "one"):
                m, p = times[name, what]
                per = m / ((B if what == "batch" else 1) * (skill.T - 1)) * 1e6
                rows.append((label, name, f"reproduce_batch, {B} contexts" if what == "batch" else "reproduce, 1 context",
                             m * 1e3, p * 1e3, per, f"{speed:.2f}"))
        for what in ("batch", "one"):
            ratios.append((label, what, times["limits=True (joint, velocity, acceleration)", what][0] / times["joint limits only", what][0]))
    print(table(("task", "limits", "rollout", "median ms", "p90 ms", "µs / context-step", "max speed / URDF limit"), rows))
    print()
    print("limits=True / joint limits only (medians, same run): " +
          "; ".join(f"{label}, {'batch' if what == 'batch' else 'one context'}: {r:.2f}×" for label, what, r in ratios))
    print(f"\n{machine()}. Rerun: python benchmarks/limits.py")


if __name__ == "__main__":
    main()

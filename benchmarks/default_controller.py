"""The default controller: joint space beside latent space, both with the robot's limits.

For every shipped task without task frames: the grasp and goal errors (scenes.evaluate.outcome,
millimetres, the worst hand) inside the demonstrated spread (the scene's test positions there and
5 random positions; and the same from a start posture 0.3 rad away from the learned one in every
joint, alternating signs, inside the joint limits) and at the scene's test positions outside it
(some beyond reach); a grasp the gripper never closed at (the phase, waiting for the hand, never
came to it) is "not closed" and a miss; for real-like recordings of a 7-joint arm (the Panda, 12 reaching recordings
written by pbdqp.recordings.synthetic): the leave-one-out end error, each recording's target
reached from its own start posture by a skill learned from the 11 others, the same targets pushed
to twice their offset from the demonstrated centre, and the held-out targets from a start 0.3 rad
away from the recording's in every joint (a measured posture off the demonstrated ones).

Run: python benchmarks/default_controller.py   (several minutes)
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np

from _common import machine, table
from pbdqp import learn, reproduce
from pbdqp.learning.demos import DemoSet
from pbdqp.recordings.importer import import_recordings
from pbdqp.recordings.synthetic import write_reaching_set
from pbdqp.scenes import grasp_points, load, outcome
from pbdqp.scenes.folders import evaluation_contexts

TASKS = ["chess", "bucket", "sugar_left", "sugar_right", "panda_cube", "panda_down", "baxter_box"]
SPACES = ("joint", "latent")
RANDOM = 5


def task_rows():
    rows = []
    rng = np.random.default_rng(7)
    for name in TASKS:
        task = load(name)
        robot = task.robot
        skill = learn(task.demos)
        centre = np.array(task.scene["object"]["position"], float)
        spread = np.array(task.scene["object"].get("spread", [0, 0, 0]), float)
        tests = [p for p, _ in evaluation_contexts(task.scene)]
        inside = [p for p in tests if np.all(np.abs(p - centre) <= spread + 1e-9)]
        groups = {"inside": inside + list(centre + rng.uniform(-1, 1, (RANDOM, 3)) * spread),
                  "outside": [p for p in tests if not np.all(np.abs(p - centre) <= spread + 1e-9)]}
        groups["inside, start 0.3 rad away"] = groups["inside"]
        learned = reproduce(skill, robot, grasp_points(task.scene, centre, robot), limits=False).theta[0]
        signs = np.where(np.arange(robot.n_joints) % 2 == 0, 1.0, -1.0)
        away = np.clip(learned + 0.3 * signs, robot.lower + 0.05, robot.upper - 0.05)
        for space in SPACES:
            for group, positions in groups.items():
                if not positions:
                    continue
                grasp, goal = [], []
                theta0 = away if "away" in group else None
                for p in positions:
                    rep = reproduce(skill, robot, grasp_points(task.scene, p, robot), space=space, theta0=theta0)
                    res = outcome(rep, task.scene, robot)
                    g = [d for d in res["grasp_distance"].values() if d is not None]
                    grasp.append(max(g) if g else np.nan)
                    goal.append(max(res["goal_distance"].values()))
                grasp, goal = 1e3 * np.array(grasp), 1e3 * np.array(goal)
                closed = ~np.isnan(grasp)  # not closed: the phase never came to the grasp (a miss)
                both = np.where(closed, np.fmax(grasp, goal), np.inf)
                rows.append((name, robot.n_joints, space, f"{len(positions)} {group}",
                             round(float(np.median(grasp[closed])), 1) if closed.any() else "not closed",
                             round(float(grasp.max()), 1) if closed.all() else f"{int((~closed).sum())} not closed",
                             round(float(np.median(goal)), 1), round(float(goal.max()), 1), f"{int(np.sum(both <= 10))}/{len(positions)}"))
    return rows


def recorded_rows():
    rows = []
    robot = load("panda_cube").robot
    with tempfile.TemporaryDirectory() as folder:
        write_reaching_set(Path(folder), robot, n=12, seed=5, fmt="csv", far_end=False, cut_short=False, extra_topics=False)
        demos = import_recordings("reach", sorted(Path(folder).glob("*.csv")), robot, write=False).demos
    n = demos.theta.shape[0]
    ends = demos.x[:, -1, :3]
    errors = {(s, k): [] for s in SPACES for k in (1, 2, "away")}
    signs = np.where(np.arange(robot.n_joints) % 2 == 0, 1.0, -1.0)
    for k in range(n):
        keep = [i for i in range(n) if i != k]
        sub = DemoSet(demos.t, demos.theta[keep], demos.x[keep], demos.h[keep], demos.objects[keep], meta=demos.meta)
        skill = learn(sub)
        centre = sub.objects[:, :3].mean(axis=0)
        for scale in (1, 2):
            target = centre + scale * (ends[k] - centre)
            for space in SPACES:
                rep = reproduce(skill, robot, target, space=space, theta0=demos.theta[k, 0])
                errors[space, scale].append(1e3 * np.linalg.norm(rep.x[-1, :3] - target))
        away = np.clip(demos.theta[k, 0] + 0.3 * signs, robot.lower + 0.05, robot.upper - 0.05)
        for space in SPACES:
            rep = reproduce(skill, robot, ends[k], space=space, theta0=away)
            errors[space, "away"].append(1e3 * np.linalg.norm(rep.x[-1, :3] - ends[k]))
    for space in SPACES:
        for scale in (1, 2, "away"):
            e = np.array(errors[space, scale])
            what = {1: "held-out targets", 2: "targets at 2× their offset", "away": "held-out, start 0.3 rad away"}[scale]
            rows.append((f"recorded reach, {what}",
                         robot.n_joints, space, f"{n} held out", "-", "-", round(float(np.median(e)), 1), round(float(e.max()), 1),
                         f"{int(np.sum(e <= 10))}/{n}"))
    return rows


def main():
    warnings.simplefilter("ignore")  # extrapolation is expected at the random and pushed positions
    rows = task_rows() + recorded_rows()
    print(table(("task", "joints", "space", "positions", "grasp median [mm]", "grasp max [mm]", "goal median [mm]",
                 "goal max [mm]", "both ≤ 1 cm"), rows))
    print()
    print(f"{machine()}. Rerun: python benchmarks/default_controller.py")


if __name__ == "__main__":
    main()

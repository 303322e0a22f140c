"""This tree against an older commit of pbdqp, both in one process: the same calls timed in
alternation (old, new, new, old, ...), so the ratios share the machine's state (these machines are
shared; separate processes minutes apart differ by up to 1.6× on the same code).

The old commit's package, robots and tasks are extracted (``git archive``) into a temporary folder
as the package ``pbdqp_old`` (every import inside pbdqp is relative, so both load side by side;
numba compiles the old kernels once, into that folder's cache). Each package learns its own chess
skill from its own task and times: one reproduce() call (defaults), one with limits=False and a
user's JointLimits, a Controller's 99 ticks, and reproduce_batch of 256 contexts; and its own
panda_wall skill: one reproduce() call with Collisions (the wall, 1 cm margin, the fitted balls).

Run: python benchmarks/tree_ab.py COMMIT   (e.g. a commit before a change; about two minutes)
"""

from __future__ import annotations

import importlib
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from _common import machine, table

HERE = Path(__file__).resolve().parent
CALLS = {"reproduce(), defaults": 1500, "reproduce(), limits=False + JointLimits": 1500, "Controller, 99 ticks": 200,
         "reproduce_batch, 256 contexts": 30, "reproduce(), panda_wall + Collisions": 300}


def extract(commit: str, folder: Path) -> None:
    """The commit's pbdqp/, robots/ and tasks/ under ``folder``, the package renamed pbdqp_old."""
    archive = subprocess.run(["git", "-C", str(HERE.parent), "archive", commit, "pbdqp", "robots", "tasks"], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    (folder / "pbdqp").rename(folder / "pbdqp_old")


def calls(package: str) -> dict:
    """name → a call of that package, warmed up."""
    P = importlib.import_module(package)
    scenes, qp = importlib.import_module(package + ".scenes"), importlib.import_module(package + ".qp")
    task = scenes.load("chess")
    robot, skill, o = task.robot, P.learn(task.demos), task.demos.objects[2]
    user = [qp.JointLimits()]
    controller = P.Controller(skill, robot)
    many = np.array([scenes.grasp_points(task.scene, [x, -0.08, -0.05], robot) for x in np.linspace(0.09, 0.15, 256)])

    def ticks():
        theta = controller.reset(o)
        while not controller.done:
            theta = controller.step(theta)

    wall = scenes.load("panda_wall")
    wall_skill, wall_o = P.learn(wall.demos), np.array(wall.scene["object"]["position"])
    walls = [qp.Collisions(wall.robot, wall.obstacles, margin=0.01)]
    out = dict(zip(CALLS, (lambda: P.reproduce(skill, robot, o), lambda: P.reproduce(skill, robot, o, limits=False, constraints=user),
                           ticks, lambda: P.reproduce_batch(skill, robot, many),
                           lambda: P.reproduce(wall_skill, wall.robot, wall_o, constraints=walls))))
    for fn in out.values():
        fn()
    return out


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: python benchmarks/tree_ab.py COMMIT")
    commit = sys.argv[1]
    warnings.simplefilter("ignore")
    with tempfile.TemporaryDirectory() as tmp:
        extract(commit, Path(tmp))
        sys.path.insert(0, tmp)
        old, new = calls("pbdqp_old"), calls("pbdqp")
        rows, ratios = [], []
        for name, n in CALLS.items():
            times = {"old": [], "new": []}
            for i in range(n):
                order = ("old", "new") if i % 2 else ("new", "old")
                for side in order:
                    fn = old[name] if side == "old" else new[name]
                    t0 = time.perf_counter()
                    fn()
                    times[side].append(1e3 * (time.perf_counter() - t0))
            for side in ("old", "new"):
                rows.append((name, commit if side == "old" else "this tree", float(np.median(times[side])),
                             float(np.percentile(times[side], 90))))
            ratios.append(f"{name}: {np.median(times['new']) / np.median(times['old']):.2f}")
    print(table(("call", "tree", "median ms", "p90 ms"), rows))
    print("\nthis tree / " + commit + " (medians, alternating calls in one process): " + "; ".join(ratios))
    print(f"\n{machine()}. Rerun: python benchmarks/tree_ab.py {commit}")


if __name__ == "__main__":
    main()

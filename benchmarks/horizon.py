"""Whole-horizon optimisation beside the greedy rollout: time per trajectory and total H reached.

Run: python benchmarks/horizon.py
"""

import time

import numpy as np

from _common import table
from pbdqp import Robot, learn, optimize_trajectory, reproduce
from pbdqp.qp import JointLimits, VelocityLimits
from pbdqp.scenes import grasp_points, load


def main():
    robot = Robot.hoap2()
    rows = []
    for name in ("chess", "bucket", "sugar_right"):
        task = load(name)
        skill = learn(task.demos)
        o = grasp_points(task.scene, task.scene["test"]["positions"][1], robot)
        free = reproduce(skill, robot, o, space="joint", limits=False)
        lower, upper = robot.lower.copy(), robot.upper.copy()
        j = int(np.argmax(np.ptp(free.theta, axis=0)))
        upper[j] = np.percentile(free.theta[:, j], 60)
        limited = [JointLimits(lower=lower, upper=upper), VelocityLimits(2.0)]
        for label, constraints in (("no limits", []), (f"joint {j} limited, |θ̇| ≤ 2 rad/s", limited)):
            t0 = time.perf_counter()
            greedy = reproduce(skill, robot, o, solver="daqp" if constraints else "analytic", space="joint", constraints=constraints,
                               limits=False)
            tg = time.perf_counter() - t0
            rows.append((name, label, "greedy", tg * 1e3, greedy.H[1:].sum(), "-"))
            for method in ("qp", "nlp"):
                t0 = time.perf_counter()
                rep = optimize_trajectory(skill, robot, o, method=method, space="joint", constraints=constraints,
                                          limits=False)
                rows.append((name, label, f"horizon {method}", (time.perf_counter() - t0) * 1e3, rep.H[1:].sum(), rep.stats["status"]))
    print(table(("task", "constraints", "controller", "ms / trajectory", "total H", "status"), rows))
    print("\nTimes include the greedy rollout that warm-starts the horizon methods.  Rerun: python benchmarks/horizon.py")


if __name__ == "__main__":
    main()

"""Every QP backend on the step problems pbdqp's controller builds, cold and warm as a controller calls them.

Run: python benchmarks/qp_backends.py   (the same as: pbdqp solvers chess panda_cube baxter_box)

The problems: every step of the default controller (joint space, the robot's joint, velocity and
acceleration limits) on three shipped tasks — chess (HOAP-2, 9 joints), panda_cube (7) and
baxter_box (14) — at the demonstrated centre, from a start 0.3 rad away in every joint (alternating
signs) so that the limits bind while the arm joins the skill: 3 × 99 problems, taken with
``Controller.step_problem`` along the controller's own daqp trajectory, whose step is the reference.
The method is :mod:`pbdqp.benchmarking.qp_backends`'s (cold: a fresh Solver per problem; warm: one
Solver over a task's problems in order, only proxsuite keeping state; every backend warmed up on
one problem first; solved = found and within 1e-6 rad of the reference step; shifted geometric
means with shifts 1e-5 s and 1e-9). "analytic" is left out (it refuses inequality constraints);
backends qpsolvers knows but this environment lacks are not shown.
"""

import numpy as np

from _common import machine, table
from pbdqp import learn
from pbdqp.benchmarking import away_start, compare_solvers, step_problems
from pbdqp.benchmarking.qp_backends import HEADERS
from pbdqp.scenes import grasp_points, load

TASKS = ("chess", "panda_cube", "baxter_box")


def main():
    sets = {}
    for name in TASKS:
        task = load(name)
        skill, robot = learn(task.demos), task.robot
        sets[name] = step_problems(skill, robot, grasp_points(task.scene, task.scene["object"]["position"], robot),
                                   away_start(skill, robot, 0.3))
    bound = sum(bool(p.G is not None and np.any(p.h - p.G @ u <= 1e-9 * (1 + np.abs(p.h)))) for s in sets.values()
                for _, p, u in s)
    result = compare_solvers(sets, progress=False)
    print(f"{sum(map(len, sets.values()))} step problems ({', '.join(TASKS)}; {bound} with an active limit row at the "
          f"reference step), solved = within {result.tolerance:g} rad of the reference step:\n")
    print(table(HEADERS, result.rows()))
    print(f"\n{machine()}. Rerun: python benchmarks/qp_backends.py")


if __name__ == "__main__":
    main()

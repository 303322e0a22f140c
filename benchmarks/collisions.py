"""The compiled step with distance rows (an obstacle, and the robot's self-collision) beside the
step with joint limits only.

Same skill (panda_wall: the Panda's cube task, a wall across the transport), same contexts, same
start, same warm-up, side by side in one run: the compiled rollout (pbdqp.reproduce, one context;
pbdqp.reproduce_batch, 64 contexts over the cores) with JointLimits only, with the robot's limits
(limits=True), with those and Collisions (the wall, 1 cm margin, the fitted balls), and with the
self-collision pairs as well, the four timed in alternating rounds (``paired_times``: 15 rounds,
so every ratio shares the machine's state). Medians and p90; the per-step time is the call's time
over its T − 1 steps (and contexts).

Beside placo (``pip install "pbdqp[bench]"``, its own environment: placo pins pinocchio 3.8): the
same Panda URDF (its collision meshes), the same 80 self-collision pairs (given to placo by link
names), the same margin (1 cm) and activation (10 cm, placo's trigger), joint limits on both sides,
99 steps from the rest posture; placo's KinematicsSolver tracks the hand path pbdqp reproduced
(a position task and a regulariser), pbdqp runs its skill (the three tasks of eq. 13). Each side's
step with self-collision is compared with its own step with joint limits only.

Run: python benchmarks/collisions.py
"""

from __future__ import annotations

import json
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np

from _common import machine, paired_times, table, timeit
from pbdqp import learn, reproduce, reproduce_batch
from pbdqp.kinematics.packages import resolve
from pbdqp.qp import Collisions, JointLimits
from pbdqp.scenes import grasp_points, load

B = 64


def placo_steps(robot, path_x, pairs, self_collision: bool, folder: Path):
    """Seconds per step of placo's KinematicsSolver tracking ``path_x`` (T, 3) from the rest posture,
    joint limits on, with or without its self-collision constraint on ``pairs`` (link names)."""
    import placo

    text = re.sub(r'filename="(package://[^"]+)"', lambda m: f'filename="{resolve(m.group(1), robot.package_dirs)}"',
                  robot.urdf_path.read_text())
    urdf, pair_file = folder / "panda.urdf", folder / "pairs.json"
    urdf.write_text(text)
    pair_file.write_text(json.dumps(pairs))
    wrapper = placo.RobotWrapper(str(urdf))
    wrapper.load_collision_pairs(str(pair_file))
    solver = placo.KinematicsSolver(wrapper)
    solver.mask_fbase(True)
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(False)
    task = solver.add_position_task(robot.hand_names[0], path_x[0])
    solver.add_regularization_task(1e-3)
    if self_collision:
        c = solver.add_avoid_self_collisions_constraint()
        c.self_collisions_margin, c.self_collisions_trigger = 0.01, 0.1

    def run():
        for j, q in zip(robot.joint_names, robot.rest):
            wrapper.set_joint(j, q)
        wrapper.update_kinematics()
        for x in path_x[1:]:
            task.target_world = x
            solver.solve(True)
            wrapper.update_kinematics()
    run()  # warm-up
    m, p = timeit(run, repeat=15)
    return m / (len(path_x) - 1), p / (len(path_x) - 1)


def main():
    warnings.simplefilter("ignore")
    task = load("panda_wall")
    robot, skill = task.robot, learn(task.demos)
    centre = np.array(task.scene["object"]["position"], float)
    rng = np.random.default_rng(3)
    O = np.array([grasp_points(task.scene, p, robot) for p in centre + rng.uniform(-0.03, 0.03, (B, 3)) * [1, 1, 0]])
    wall = Collisions(robot, task.obstacles, margin=0.01)
    both = Collisions(robot, task.obstacles, margin=0.01, self_collision=True, postures=task.demos.theta.reshape(-1, robot.n_joints))
    runs = {"joint limits only": dict(constraints=[JointLimits(robot)], limits=False),
            "limits=True": dict(limits=True),
            "limits=True + wall": dict(limits=True, constraints=[wall]),
            "limits=True + wall + self-collision": dict(limits=True, constraints=[both])}
    rows, medians = [], {}
    clearance = {}
    for name, kw in runs.items():
        rep = reproduce(skill, robot, O[0], **kw)  # warm-up (and the compile)
        reproduce_batch(skill, robot, O, engine="numba", **kw)
        clearance[name] = wall.clearances(rep.theta, geometry="meshes").min()
    for what, contexts, calls in (("reproduce, 1 context", 1, 10), (f"reproduce_batch, {B} contexts", B, 4)):
        if contexts == 1:
            fns = {name: (lambda kw=kw: reproduce(skill, robot, O[0], **kw)) for name, kw in runs.items()}
        else:
            fns = {name: (lambda kw=kw: reproduce_batch(skill, robot, O, engine="numba", **kw)) for name, kw in runs.items()}
        for name, (m, p) in paired_times(fns, rounds=15, calls=calls).items():
            medians[name, what] = m
            rows.append((name, what, m * 1e3, p * 1e3, m / (contexts * (skill.T - 1)) * 1e6, f"{1e3 * clearance[name]:.1f}"))
    rows.sort(key=lambda r: list(runs).index(r[0]))
    print(f"panda_wall: {len(both.obstacle_pairs)} body–wall pairs ({len(robot.collision.ball_radius)} balls), "
          f"{len(both.self_pairs)} self-collision pairs ({len(both.left_out)} left out: adjacent, touching at rest or in the demonstrations)")
    print()
    print(table(("constraints", "rollout", "median ms", "p90 ms", "µs / step", "wall clearance, meshes [mm]"), rows))
    print()
    for what in ("reproduce, 1 context", f"reproduce_batch, {B} contexts"):
        base = medians["joint limits only", what]
        print(f"{what}: " + "; ".join(f"{name} {medians[name, what] / base:.2f}×" for name in runs if name != "joint limits only")
              + " the joint-limits-only step (medians, same run)")
    self_only = Collisions(robot, margin=0.01, self_collision=True, postures=task.demos.theta.reshape(-1, robot.n_joints))
    rep = reproduce(skill, robot, O[0], limits=False, constraints=[JointLimits(robot), self_only])
    peers = []
    own = {"joint limits only": dict(constraints=[JointLimits(robot)]),
           "joint limits + self-collision": dict(constraints=[JointLimits(robot), self_only])}
    for label, (m, p) in paired_times({label: (lambda kw=kw: reproduce(skill, robot, O[0], limits=False, **kw))
                                       for label, kw in own.items()}).items():
        peers.append(("pbdqp reproduce (compiled, fitted balls)", label, m / (skill.T - 1) * 1e6, p / (skill.T - 1) * 1e6))
    import importlib.util
    if importlib.util.find_spec("placo") is None:
        print("\nplaco is not installed (pip install \"pbdqp[bench]\" in its own environment): no peer rows")
    else:
        pairs = sorted({tuple(sorted((self_only.model.bodies[a].link, self_only.model.bodies[b].link))) for a, b in self_only.self_pairs})
        with tempfile.TemporaryDirectory() as folder:
            for label, on in (("joint limits only", False), ("joint limits + self-collision", True)):
                m, p = placo_steps(robot, rep.x[:, :3], [list(q) for q in pairs], on, Path(folder))
                peers.append(("placo KinematicsSolver (coal, meshes)", label, m * 1e6, p * 1e6))
        print(f"\nBeside placo: {len(pairs)} link pairs ({len(self_only.self_pairs)} geometry pairs) on both sides, "
              "1 cm margin, 10 cm activation, one step:")
        print()
        print(table(("controller", "constraints", "median µs / step", "p90 µs / step"), peers))
        for who in ("pbdqp reproduce (compiled, fitted balls)", "placo KinematicsSolver (coal, meshes)"):
            base, withc = (r[2] for r in peers if r[0] == who)
            print(f"\n{who}: self-collision {withc / base:.2f}× its joint-limits-only step")
    print(f"\n{machine()}. Rerun: python benchmarks/collisions.py")


if __name__ == "__main__":
    main()

"""Hands held in orientation: the Panda task panda_down (gripper pointing down) learned with the
gripper's pose, for three lengths L of the orientation coordinates, beside the paper's
position-only hand paths, on the same demonstrations and the same random object positions; and
what the three extra rows cost a controller step.

Run: python benchmarks/orientation.py

x of a hand held in orientation is (p, L Log(R_refᵀR)): L (metres per radian) weighs a turn
against a displacement in the PCA, the covariance floor and the metric. The position-only model
is the same demonstrations with the orientation rows dropped (the paper's x and y). The first row is
panda_cube, the same task whose scene does not hold the gripper's orientation at all (its teacher
tracks positions only): what a user gets without orientation, judged by the same rule. N object
positions are drawn inside 80 % of the demonstrated spread, and N more up to 2.5 times it (beyond
the demonstrations: how the models extrapolate), seed 2026. A success is a grasp
within 1 cm and 5° of the demonstrated orientation (pointing down) and the cube within 1 cm of
its goal. "x: d → D" is the PCA of the hand coordinates x (d coordinates, D latent). Controllers: the
paper's (latent space, analytic step) and the joint-space QP with joint
limits (compiled active-set QP).
"""

import numpy as np

from _common import machine, table, timeit
from pbdqp import Controller, DemoSet, learn, reproduce
from pbdqp.kinematics import so3
from pbdqp.qp import JointLimits
from pbdqp.scenes import load
from pbdqp.scenes.evaluate import closed_interval, grasp_rotation, outcome
from pbdqp.scenes.folders import scene_robot

N = 30
LENGTHS = (0.02, 0.1, 0.5)


def robot_with(task, orientation, length=None):
    spec = dict(task.scene["robot"], orientation=orientation)
    if length is not None:
        spec["orientation_length"] = length
    return scene_robot({"name": task.name, "robot": spec}, task.path)


def demos_for(robot, demos):
    """The same demonstrations (θ, h, objects) with x recomputed for ``robot``'s hand coordinates."""
    x = robot.hands(demos.theta.reshape(-1, robot.n_joints)).reshape(demos.n, demos.T, -1)
    return DemoSet(demos.t, demos.theta, x, demos.h, demos.objects, dict(demos.meta, robot=robot.identity()))


def main():
    task = load("panda_down")
    hand = "panda_hand_tcp"
    wanted = grasp_rotation(task.scene, hand)
    pose_robot = task.robot
    rng = np.random.default_rng(2026)
    centre, spread = np.array(task.scene["object"]["position"]), np.array(task.scene["object"]["spread"])
    sets = [("inside 80 % of the spread", centre + rng.uniform(-0.8, 0.8, (N, 3)) * spread),
            ("up to 2.5× the spread", centre + rng.uniform(-2.5, 2.5, (N, 3)) * spread)]
    positions = sets[0][1]
    models = [("position only (the paper's x, y)", robot_with(task, []))]
    models += [(f"pose, L = {L:g} m/rad" + (" (default)" if L == pose_robot.orientation_length else ""), robot_with(task, [hand], L))
               for L in LENGTHS]
    cube = load("panda_cube")  # the same pick and place, scene and teacher without orientation
    models.insert(0, ("panda_cube: no orientation in the scene", cube.robot))
    rows, cost = [], []
    for label, robot in models:
        skill = learn(cube.demos if label.startswith("panda_cube") else demos_for(robot, task.demos))
        for controller, kw in (("paper's (latent, analytic)", dict(space="latent", limits=False)),
                               ("joint QP, joint limits", dict(space="joint", constraints=[JointLimits(robot)], limits=False))):
            for where, points in sets:
                grasp, turn, goal = [], [], []
                for o in points:
                    rep = reproduce(skill, robot, o, **kw)
                    res = outcome(rep, task.scene, robot)
                    grasp.append(res["grasp_distance"][hand])
                    goal.append(res["goal_distance"][hand])
                    R = pose_robot.hand_poses(rep.theta[closed_interval(rep.h[:, 0])[0]])[1][0]  # the FK's, for every model
                    turn.append(np.degrees(so3.angle(R, wanted)))
                grasp, turn, goal = np.array(grasp) * 1e3, np.array(turn), np.array(goal) * 1e3
                ok = int(((grasp <= 10) & (turn <= 5) & (goal <= 10)).sum())
                rows.append((where, label, controller, f"{skill.x.d} → {skill.x.pca.A.shape[1]}", f"{ok}/{N}",
                             float(np.median(grasp)), float(np.median(turn)),
                             float(turn.max()), float(np.median(goal)), float(np.percentile(goal, 90))))
        if label.startswith("position only") or "default" in label:
            o = positions[0]
            for controller, kw in (("paper's (latent, analytic)", dict(space="latent", limits=False)),
                                   ("joint QP, joint limits", dict(space="joint", constraints=[JointLimits(robot)], limits=False))):
                reproduce(skill, robot, o, **kw)  # compiled once
                step = timeit(lambda: reproduce(skill, robot, o, **kw), repeat=15)
                ctl = Controller(skill, robot, **kw)
                ctl.reset(o)
                theta = ctl.step(robot.rest)

                def tick():
                    if ctl.done:
                        ctl.reset(o)
                    ctl.step(theta)
                tick_t = timeit(tick, repeat=15, number=200)
                cost.append(("position only" if label.startswith("position") else "pose (3 more rows)", controller,
                             step[0] / (skill.T - 1) * 1e6, step[1] / (skill.T - 1) * 1e6, tick_t[0] * 1e6, tick_t[1] * 1e6))
    print(f"machine: {machine()}")
    rows.sort(key=lambda r: r[0] != sets[0][0])
    print(table(("object positions", "model", "controller", "x: d → D (PCA)", "success", "grasp median mm", "turn median °", "turn max °",
                 "goal median mm", "goal p90 mm"), rows))
    print()
    print(table(("hand coordinates", "controller", "rollout µs/step median", "p90", "Controller.step µs median", "p90"), cost))
    print(f"\n{N} object positions (seed 2026); timings measured side by side in this run. "
          "Rerun: python benchmarks/orientation.py")


if __name__ == "__main__":
    main()

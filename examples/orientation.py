"""Hands held in orientation: the Panda's gripper kept pointing down, learned with its pose.

Run: python examples/orientation.py     (needs the robots extra)

Learns panda_down (the gripper's position and orientation, x = (p, L Log(R_refᵀR))) and reports,
at a new cube position, how far the gripper turns from pointing down at the grasp.
"""

import numpy as np

from pbdqp import learn, reproduce
from pbdqp.kinematics import so3
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points, load
from pbdqp.scenes.evaluate import closed_interval


def main():
    task = load("panda_down")
    gripper = task.robot                 # gripper.n_x == 6
    skill = learn(task.demos)
    o = grasp_points(task.scene, [0.52, 0.02, 0.10], gripper)
    rep = reproduce(skill, gripper, o, space="joint", constraints=[JointLimits(gripper)])
    grasp = closed_interval(rep.h[:, 0])[0]
    R = gripper.orientations(rep.x[grasp])[0]          # world ← gripper at the grasp
    down = so3.exp(np.array([np.pi, 0.0, 0.0]))
    print(f"grasp {1e3 * np.linalg.norm(rep.x[grasp, :3] - o):.1f} mm from the cube, "
          f"gripper {np.degrees(so3.angle(R, down)):.2f}° from pointing down")


if __name__ == "__main__":
    main()

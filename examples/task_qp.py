"""A task QP without a learned skill: an arm's tool tracks a moving pose (pink's arm examples).

Run: python examples/task_qp.py [--robot ur5|panda] [--seconds 4]

The tool frame of a UR5 or a Panda (example-robot-data) follows a target moving on a 10 cm circle
while turning about its axis, with a frame task (position and orientation), a small posture task
towards the start, the URDF's joint and velocity limits, dt = 10 ms, one daqp step each tick
(:func:`pbdqp.qp.task_step`). Prints the median and worst distance from the moving target after
the first second (the approach) and the fastest joint against its velocity limit.
"""

import argparse

import numpy as np
import pinocchio as pin

from pbdqp import Robot
from pbdqp.qp import FrameTask, JointLimits, PostureTask, Solver, VelocityLimits, task_step

ARMS = {
    "ur5": ("package://example-robot-data/robots/ur_description/urdf/ur5_joint_limited_robot.urdf",
            ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"],
            "tool0", [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]),
    "panda": ("package://example-robot-data/robots/panda_description/urdf/panda.urdf",
              [f"panda_joint{i}" for i in range(1, 8)], "panda_hand_tcp", [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
}
DT = 0.01


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=sorted(ARMS), default="ur5")
    parser.add_argument("--seconds", type=float, default=4.0)
    args = parser.parse_args()
    urdf, joints, frame, start = ARMS[args.robot]
    robot = Robot.from_urdf(urdf, joints=joints, hands=[frame], rest=start)
    theta = np.array(start)
    tool = FrameTask(frame, position_cost=1.0, orientation_cost=0.5, gain=0.5, lm_damping=1e-3)
    tool.set_target_from(robot, theta)
    home = tool.target.copy()
    tasks = [tool, PostureTask(cost=1e-2, target=theta)]
    limits = [JointLimits(), VelocityLimits.from_robot(robot)]
    solver = Solver("daqp")
    errors, fastest = [], 0.0
    for k in range(int(round(args.seconds / DT))):
        t = k * DT
        target = home.copy()
        target.translation = home.translation + 0.1 * np.array([0.0, np.sin(t), 1.0 - np.cos(t)])
        target.rotation = home.rotation @ pin.exp3(np.array([0.0, 0.0, 0.3 * np.sin(t)]))
        tool.set_target(target)
        step = task_step(robot, theta, tasks, DT, solver=solver, constraints=limits)
        theta = step.theta
        fastest = max(fastest, float(np.max(np.abs(step.velocity) / robot.max_velocity)))
        if t >= 1.0:
            errors.append(np.linalg.norm(robot.hands(theta) - target.translation))
    errors = 1000 * np.array(errors)
    print(f"{args.robot}: {len(errors)} ticks after the first second, median {np.median(errors):.1f} mm, "
          f"worst {errors.max():.1f} mm from the moving target; fastest joint at {fastest:.2f} of its velocity limit")


if __name__ == "__main__":
    main()

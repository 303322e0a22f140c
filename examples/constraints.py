"""Constraints: joint limits, a velocity bound and a half-space for the hand, in the QP controller.

Run: python examples/constraints.py

Learns the Chess task and reproduces it three ways at a test position: the paper's unconstrained
controller (latent space, analytic step: limits=False), the joint-space QP with the robot's own
limits (the default: joint limits, the URDF's velocity limits, an acceleration bound), and the same
with a 1 rad/s joint-speed bound and the right hand kept above a plane 4.8 cm below the waist axis
(2 mm above the piece's grasp point).
Prints how far each goes outside the limits, its fastest joint and its lowest hand point.
"""

import numpy as np

from pbdqp import Robot, learn, reproduce
from pbdqp.qp import HalfSpace, VelocityLimits
from pbdqp.scenes import grasp_points, load


def main():
    robot = Robot.hoap2()
    task = load("chess")
    skill = learn(task.demos)
    o = grasp_points(task.scene, [0.13, -0.07, -0.05], robot)
    runs = {
        "paper (latent, analytic)": reproduce(skill, robot, o, space="latent", solver="analytic", limits=False),
        "joint QP + the robot's limits": reproduce(skill, robot, o, space="joint"),
        "+ 1 rad/s, hand above z = -0.048": reproduce(skill, robot, o, space="joint", constraints=[
            VelocityLimits(1.0), HalfSpace("r_hand", [0, 0, 1], -0.048)]),
    }
    dt = skill.demos.t[1] - skill.demos.t[0]
    for name, rep in runs.items():
        outside = max(float(np.max(rep.theta - robot.upper)), float(np.max(robot.lower - rep.theta)), 0.0)
        speed = float(np.abs(np.diff(rep.theta, axis=0)).max() / dt)
        print(f"{name:34s} outside the limits by {outside:.4f} rad, fastest joint {speed:.2f} rad/s, "
              f"lowest right hand z {rep.x[:, 2].min():+.4f} m")


if __name__ == "__main__":
    main()

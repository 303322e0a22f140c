"""Your robot: any fixed-base URDF. The Franka Panda of example-robot-data picks a cube and places it.

Run: python examples/your_robot.py     (needs the robots extra: pip install ".[robots]")

Builds the robot from its URDF (joints, hand frame, rest posture), learns the shipped panda_cube
demonstrations, reproduces the task at a new cube position with the joint-space QP and the
robot's joint limits, and prints the grasp and goal errors.
"""

from pbdqp import Robot, learn, reproduce
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points, load
from pbdqp.scenes.evaluate import outcome

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def main():
    panda = Robot.from_urdf("package://example-robot-data/robots/panda_description/urdf/panda.urdf",
                            joints=JOINTS, hands=["panda_hand_tcp"],
                            rest=[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    task = load("panda_cube")            # its scene names the same robot in a [robot] table
    skill = learn(task.demos)            # refuses demonstrations made with another robot
    cube = [0.53, 0.03, 0.10]
    rep = reproduce(skill, panda, grasp_points(task.scene, cube, panda), space="joint",
                    constraints=[JointLimits(panda)])
    result = outcome(rep, task.scene, panda)
    print(f"{panda}: grasp {1e3 * result['grasp_distance']['panda_hand_tcp']:.1f} mm, "
          f"goal {1e3 * result['goal_distance']['panda_hand_tcp']:.1f} mm, limits respected: {result['limits_respected']}")


if __name__ == "__main__":
    main()

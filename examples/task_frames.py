"""Task frames: an object that turns, and a goal given at run time (task-parameterized skills).

Run: python examples/task_frames.py

Learns chess_goal, whose demonstrations place a goal square anew each time, and pushes the piece to
two goal squares the demonstrations never used; prints where the piece ends against each goal.
"""

import numpy as np

from pbdqp import Robot, learn, reproduce
from pbdqp.learning.frames import yaw_transform
from pbdqp.scenes import load
from pbdqp.scenes.evaluate import goal_point, object_path


def main():
    robot = Robot.hoap2()
    task = load("chess_goal")
    skill = learn(task.demos)            # skill.frames == ["object", "goal"]
    piece = yaw_transform([0.12, -0.08, -0.05])
    for goal in ([0.19, -0.07, -0.05], [0.20, -0.10, -0.05]):
        frames = {"object": piece, "goal": yaw_transform(goal)}
        rep = reproduce(skill, robot, None, frames=frames)
        end = object_path(rep, 0)[-1]
        target = goal_point(task.scene, rep.object_position[:3], "r_hand", frames)
        print(f"goal square at {goal}: the piece ends {1e3 * np.linalg.norm(end - target):.1f} mm from it")


if __name__ == "__main__":
    main()

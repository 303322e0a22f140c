"""The chess task in closed loop on a simulated HOAP-2 (MuJoCo): the Controller is called at 100 Hz
with the simulated joint angles, the servos lag its commands, the closed hand holds the piece.

Run: python examples/mujoco_chess.py [--positions N] [--no-limits] [--figure tracking.png]
(needs the sim extra: pip install ".[sim]")

Prints, per object position, the grasp distance of the kinematic rollout (reproduce: the robot
follows every command exactly) beside the simulated one, where the piece was let go and where it came to
rest against its goal, and the tracking error between the commands and the simulated joints; with
--figure, draws the commanded and simulated angles of the right arm.
"""

import argparse

import numpy as np

from pbdqp import Controller, learn, reproduce
from pbdqp.scenes import grasp_points, load
from pbdqp.scenes.evaluate import outcome
from pbdqp.sim.mujoco_scene import MujocoScene


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--positions", type=int, default=5, help="object positions: the scene's and N − 1 drawn inside ±2.5 cm")
    parser.add_argument("--no-limits", dest="limits", action="store_false",
                        help="without the robot's joint, velocity and acceleration limits (the paper's unconstrained controller)")
    parser.add_argument("--control-dt", type=float, default=0.01, help="seconds between controller ticks")
    parser.add_argument("--figure", help="save the command/simulation plot of the first position here")
    args = parser.parse_args(argv)
    task = load("chess")
    robot, skill = task.robot, learn(task.demos)
    centre = np.array(task.scene["object"]["position"])
    rng = np.random.default_rng(0)
    positions = [centre] + [centre + rng.uniform(-1, 1, 3) * [0.025, 0.025, 0.0] for _ in range(args.positions - 1)]
    print(f"{'object (m)':>24} | kinematic grasp/goal mm | grasp mm | released mm | at rest mm | joints max/RMS rad | hand max/RMS mm")
    first = None
    for position in positions:
        sim = MujocoScene(robot, task.scene, position)
        run = sim.run(Controller(skill, robot, space="joint", limits=args.limits), control_dt=args.control_dt)
        first = first or run
        tr = run.tracking
        plan = outcome(reproduce(skill, robot, grasp_points(task.scene, position, robot), space="joint",
                                 limits=args.limits), task.scene, robot)
        print(f"{np.array2string(position, precision=3):>24} | "
              f"{1e3 * plan['grasp_distance']['r_hand']:10.1f} / {1e3 * plan['goal_distance']['r_hand']:<10.1f} | "
              f"{1e3 * run.grasp_distance['r_hand']:8.1f} | "
              f"{1e3 * run.release_distance['r_hand']:11.1f} | {1e3 * run.goal_distance['r_hand']:10.1f} | "
              f"{tr['max_rad']:.4f} / {tr['rms_rad']:.4f} | {1e3 * tr['max_hand_m']:.1f} / {1e3 * tr['rms_hand_m']:.1f}")
    print("Rerun: python examples/mujoco_chess.py" + ("" if args.limits else " --no-limits"))
    if args.figure:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        arm = [i for i, n in enumerate(robot.joint_names) if n.startswith("r_")]
        fig, axes = plt.subplots(len(arm), 1, sharex=True, figsize=(7, 1.6 * len(arm)))
        for ax, i in zip(axes, arm):
            ax.plot(first.t, first.command[:, i], label="command")
            ax.plot(first.t, first.measured[:, i], "--", label="simulated")
            ax.set_ylabel(f"{robot.joint_names[i]}\n(rad)", fontsize=8)
        axes[0].legend(fontsize=8)
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        fig.savefig(args.figure, dpi=120)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()

"""Constraints: joint limits, a velocity bound and a half-space for the hand, in the QP controller.

Run: python examples/constraints.py

Learns the Chess task and reproduces it three ways at a test position: the paper's unconstrained
controller (latent space, analytic step: limits=False), the joint-space QP with the robot's own
limits (the default: joint limits, the URDF's velocity limits, an acceleration bound), and the same
with a 1 rad/s joint-speed bound and the right hand kept above a plane 4.8 cm below the waist axis
(2 mm above the piece's grasp point).
Prints how far each goes outside the limits, its fastest joint and its lowest hand point. Then one
step built by hand: a task of your own added to the controller's (``extra_tasks``), the step's
StepState and qpsolvers.Problem taken from the Controller (``step_problem``), solved with two
backends and compared with the controller's own step; then the same task in every entry point
(reproduce, reproduce_batch, optimize_trajectory), each printing the torso's range against the default.
"""

import numpy as np
import qpsolvers

import warnings

from pbdqp import Controller, Robot, learn, optimize_trajectory, reproduce, reproduce_batch
from pbdqp.qp import HalfSpace, Task, VelocityLimits
from pbdqp.scenes import grasp_points, load


class KeepTorsoStill(Task):
    """w (θ̇_torso)² per step: a task of one's own, residual M u − c with weight W (rad⁻²)."""

    name = "keep_torso_still"

    def __init__(self, weight: float):
        self.weight = weight

    def residual(self, state):
        M = state.S[:1]  # the torso joint's step (θ̇ = S u), the first joint of HOAP-2
        return M, np.zeros(1), np.array([[self.weight]])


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
    # one step by hand, with a task of one's own added to the controller's (eq. 13's and the damping)
    controller = Controller(skill, robot, solver="daqp", extra_tasks=[KeepTorsoStill(1e5)])
    theta = controller.reset(o)
    state, problem = controller.step_problem(theta)  # the next step, built and not taken
    print(f"step {state.j}: {problem.P.shape[0]} unknowns, {len(problem.h)} inequality rows "
          f"({', '.join(name for name, _, _ in problem.constraint_rows)})")
    by_daqp = state.theta + state.S @ qpsolvers.solve_problem(problem, "daqp").x
    by_proxqp = state.theta + state.S @ qpsolvers.solve_problem(problem, "proxqp", eps_abs=1e-10).x
    taken = controller.step(theta)
    print(f"the controller's step against it solved by hand: daqp {np.abs(by_daqp - taken).max():.1e} rad, "
          f"proxqp {np.abs(by_proxqp - taken).max():.1e} rad")
    # the same task in every entry point: the torso's range of motion against the default's
    mine = [KeepTorsoStill(1e5)]
    default = np.ptp(reproduce(skill, robot, o).theta[:, 0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the batch says its contexts run one after the other
        batch = reproduce_batch(skill, robot, o[None], extra_tasks=mine)
    ranges = {"reproduce": reproduce(skill, robot, o, extra_tasks=mine).theta[:, 0],
              "reproduce_batch": batch.theta[0, :, 0],
              "optimize_trajectory": optimize_trajectory(skill, robot, o, extra_tasks=mine).theta[:, 0]}
    for name, torso in ranges.items():
        print(f"{name:20s} with KeepTorsoStill(1e5): torso range {np.ptp(torso) / default:.2f} of the default's")

if __name__ == "__main__":
    main()

"""pbdqp's task QP beside pink's solve_ik on pink's own problems: one step from any posture.

Run: python benchmarks/task_qp.py   (pink from the bench extra: pip install ".[bench]")

Each row is a rollout of 50 steps of the same problem on both sides: an arm (UR5, Panda, from
example-robot-data; the Panda's fingers locked) tracks a moving target pose of its tool frame with
a frame task (position cost 1, orientation cost 0.5, gain 0.8, Levenberg–Marquardt 1e-3) and a
posture task (cost 1e-2 towards the rest posture), within the joint limits and the URDF's velocity
limits (pink's ConfigurationLimit with its gain 1, its VelocityLimit), dt = 10 ms, daqp on both
sides, Tikhonov damping 1e-12, the target set with ``set_target`` (a copy) on both sides. A step is
pink's ``solve_ik`` and ``Configuration.update``, or pbdqp's ``task_step`` (the Python step: its
kinematics, the QP through qpsolvers), or a :class:`pbdqp.qp.TaskQP` made once, ``posture(θ)`` per
step (compiled: its frame kinematics, the QP and the dual active set in one numba call). The
rollouts are timed in alternating rounds (ten of each per round, the first a warm-up) so the
ratios share the machine's state; times are per step.

Then one reproduce() of a learned skill (HOAP-2's chess) alone, with a posture task or a frame task
added (both in the compiled rollout) and with the frame task written as one's own (the Python step).

"one's own" is the same frame task written as a user would (a class with a ``residual(state)``
returning M, c, W from pinocchio's log6 and Jlog6, pink's Levenberg–Marquardt term included): with
``TaskQP`` its residual is evaluated in Python at every step (its shapes and values checked) and its
terms handed to the compiled step with the posture task's; with ``task_step`` all of the step is Python.
"""

import numpy as np
import pinocchio as pin

from _common import machine, paired_times, table
from pbdqp import Robot
from pbdqp.qp import FrameTask, JointLimits, PostureTask, Solver, Task, TaskQP, VelocityLimits, task_step
from pbdqp.scenes.generator import ROBOTS

STEPS = 50
DT = 0.01
ARMS = ("ur5", "panda")


def arm(name):
    """(pbdqp Robot, pinocchio model of exactly its joints (the others locked at their neutral), tool frame)."""
    spec = ROBOTS[name].robot
    robot = Robot.from_urdf(spec["urdf"], joints=spec["joints"], hands=spec["hands"], rest=spec["rest"])
    model = robot.model
    locked = [model.getJointId(n) for n in model.names[1:] if n not in robot.joint_names]
    reduced = pin.buildReducedModel(model, locked, robot.configuration(robot.rest)) if locked else model
    return robot, reduced, spec["hands"][0]


def targets(start: pin.SE3, steps=STEPS):
    """The moving target poses: a Lissajous drift of 10–15 cm and a turning wrist."""
    out = []
    for k in range(steps):
        T = start.copy()
        T.translation = start.translation + np.array([0.1 * np.sin(0.05 * k), 0.15 * np.sin(0.03 * k), 0.05])
        T.rotation = start.rotation @ pin.exp3(np.array([0.3 * np.sin(0.02 * k), 0.0, 0.2]))
        out.append(T)
    return out


class OwnFrameTask(Task):
    """The frame task as a user writes one: the residual from the state's frame kinematics, pink's
    gain (0.8) and Levenberg–Marquardt term (μ ‖Δθ‖², μ = lm ‖C gain e‖²) included: the same work."""

    name = "own frame"

    def __init__(self, frame, cost, lm=1e-3):
        self.frame, self.C, self.lm, self.target = frame, np.diag(np.asarray(cost, float)), lm, None

    def set_target(self, T):
        self.target = T.copy()

    def residual(self, state):
        T, J = state.frame(self.frame)
        E = self.target.actInv(T)
        c = -0.8 * pin.log6(E).vector
        Cc = self.C @ c
        n = J.shape[1]
        W = np.zeros((6 + n, 6 + n))
        W[:6, :6] = self.C.T @ self.C
        W[6:, 6:] = self.lm * float(Cc @ Cc) * np.eye(n)
        return np.vstack([pin.Jlog6(E) @ J, np.eye(n)]), np.concatenate([c, np.zeros(n)]), W


def rollouts(name):
    import pink
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask as PinkFrame, PostureTask as PinkPosture

    robot, model, frame = arm(name)
    rest = np.array(robot.rest)
    start = robot.frame_kinematics(rest, [robot.frame_id(frame)], jacobian=False)[0][0]
    poses = targets(start)
    pink_tasks = [PinkFrame(frame, position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3, gain=0.8), PinkPosture(cost=1e-2)]
    pink_tasks[1].set_target(rest)
    pink_limits = [ConfigurationLimit(model, config_limit_gain=1.0), VelocityLimit(model)]
    ours = [FrameTask(frame, 1.0, 0.5, gain=0.8, lm_damping=1e-3), PostureTask(1e-2, target=rest)]
    own = [OwnFrameTask(frame, [1.0] * 3 + [0.5] * 3), PostureTask(1e-2, target=rest)]
    limits = [JointLimits(), VelocityLimits.from_robot(robot)]
    solver = Solver("daqp")
    final = {}

    def pink_run():
        configuration = pink.Configuration(model, model.createData(), rest)
        for T in poses:
            pink_tasks[0].set_target(T)
            v = pink.solve_ik(configuration, pink_tasks, DT, solver="daqp", limits=pink_limits)
            configuration.update(pin.integrate(model, configuration.q, v * DT))
        final["pink"] = configuration.q

    def run(tasks, key):
        def go():
            theta = rest
            for T in poses:
                tasks[0].set_target(T)  # a copy, as pink's
                theta = task_step(robot, theta, tasks, DT, solver=solver, constraints=limits).theta
            final[key] = theta
        return go

    def loop(tasks, key):
        qp = TaskQP(robot, tasks, DT, limits)
        assert qp.engine == "numba"

        def go():
            theta = rest
            for T in poses:
                tasks[0].set_target(T)
                theta = qp.posture(theta)
            final[key] = theta
        return go

    timed = paired_times({"pink": pink_run, "task_step": run(ours, "task_step"), "TaskQP": loop(ours, "TaskQP"),
                          "one's own, TaskQP": loop(own, "one's own, TaskQP"), "one's own, task_step": run(own, "one's own, task_step")})
    agree = {k: float(np.abs(final["pink"] - final[k]).max()) for k in final}
    return timed, agree


def with_a_skill():
    """reproduce() on HOAP-2's chess alone, with a posture task and with a frame task (both compiled)
    and with a task of one's own (the Python step), timed in alternating rounds: ms per call and × alone."""
    from pbdqp import learn, reproduce
    from pbdqp.scenes import grasp_points, load

    task = load("chess")
    robot, skill = task.robot, learn(task.demos)
    o = grasp_points(task.scene, task.scene["test"]["positions"][1], robot)
    hand = FrameTask("r_hand", position_cost=1.0, orientation_cost=0.0)
    hand.set_target_from(robot, robot.rest)
    own = OwnFrameTask("r_hand", [1e-3] * 3 + [1e-6] * 3, lm=0.0)
    own.target = hand.target
    calls = {"the skill alone": lambda: reproduce(skill, robot, o),
             "+ a posture task": lambda: reproduce(skill, robot, o, extra_tasks=[PostureTask(1e-2, target=robot.rest)]),
             "+ a frame task": lambda: reproduce(skill, robot, o, extra_tasks=[FrameTask("r_hand", 1e-3, 0.0, target=hand.target)]),
             "+ a task of one's own": lambda: reproduce(skill, robot, o, extra_tasks=[own])}
    timed = paired_times(calls, rounds=5, calls=6)
    alone = timed["the skill alone"][0]
    return [(name, f"{m * 1e3:.2f}", f"{p * 1e3:.2f}", f"{m / alone:.2f}") for name, (m, p) in timed.items()]


def main():
    rows = []
    for name in ARMS:
        timed, agree = rollouts(name)
        pink_median = timed["pink"][0]
        for key in timed:
            median, p90 = (v / STEPS * 1e6 for v in timed[key])
            rows.append((name, key, f"{median:.1f}", f"{p90:.1f}", f"{timed[key][0] / pink_median:.3f}",
                         f"{agree[key]:.1e}" if key != "pink" else "-"))
    print(table(("arm", "step", "median µs", "p90 µs", "× pink", "max abs(θ − θ_pink), rad"), rows))
    print("\nOne reproduce() of HOAP-2's chess (99 steps) with a task added (extra_tasks=):\n")
    print(table(("reproduce()", "median ms", "p90 ms", "× alone"), with_a_skill()))
    print(f"\n{machine()}\nRerun: python benchmarks/task_qp.py")


if __name__ == "__main__":
    main()

"""One controller step on HOAP-2, pbdqp beside pink and placo doing the same work.

Run: python benchmarks/peers.py   (peers from the bench extra: pip install ".[bench]")

Every row times whole rollouts of the Chess task (99 steps: kinematics, the step's problem, its
solution, the integration) after a warm-up, and reports the median and p90 per step over repeated
runs; a pbdqp row is one whole reproduce() call (its setup and outcome included) divided by its 99
steps, and the last column is the whole call. pbdqp's reproduce() rows and placo's rows are timed
in alternating rounds (ten calls of each per round, the first a warm-up), so the ratios between them share the
machine's state. Pairs that are compared do the same work: the same robot (HOAP-2's URDF), 9
joints, both hands as tasks, and the same constraints — none, or the robot's joint limits (pink's
ConfigurationLimit, placo's joint limits, pbdqp's JointLimits), with the joint limits active at some
steps of the Chess rollout; pbdqp's defaults (joint, velocity and acceleration limits) beside
placo's joint and velocity limits (the URDF's, at the skill's time step). pink and placo track two
hand-position targets with a posture regulariser (their frame
tasks with scalar weights); pbdqp's step is the learned one (joint, hand and hand–object tasks with
full-matrix weights, eq. 13, in the joint space with the damping of never-demonstrated directions).
The compiled constrained rollout is checked equal to daqp's (θ to 1e-6 rad).

Controller.step is the same step called once per tick from Python with the measured posture: the
compiled tick runs reproduce's kernel over one step (the call from Python included); the Python step
(pinocchio kinematics, the step's problem, the backend) is what every other configuration pays.

The machine's state is read with a fixed pure-Python loop (``_common.reference_loop``: about 0.65 s
when the machine's other tenants are idle, 0.8–1.5 s when they are busy) just before and after the
alternating rounds, and once more on the machine line.

The last section measures latency under load: 100 single-context reproduce() calls with another
process keeping one core busy, beside the quiet median.
"""

import subprocess
import sys
import time

import numpy as np

from _common import machine, paired_times, reference_loop, table
from pbdqp import Controller, Robot, learn, reproduce
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points, load

STEPS = 99


def rollout_times(fn, repeat=30):
    fn()  # warm-up (and compile)
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) / STEPS)
    return float(np.median(ts)), float(np.percentile(ts, 90))


def pink_rollout(robot, limits, steps=STEPS):
    import pink
    from pink.limits import ConfigurationLimit
    from pink.tasks import FrameTask, PostureTask

    def run():
        q = robot.configuration(robot.rest)
        configuration = pink.Configuration(robot.model, robot.model.createData(), q)
        tasks = [FrameTask(h, position_cost=1.0, orientation_cost=0.0) for h in robot.hand_names] + [PostureTask(cost=1e-3)]
        for task, h in zip(tasks, robot.hand_names):
            T = configuration.get_transform_frame_to_world(h).copy()
            T.translation = T.translation + np.array([0.06, 0.0, 0.06])  # a reach that runs into limits
            task.set_target(T)
        tasks[-1].set_target(q)
        lim = [ConfigurationLimit(robot.model)] if limits else []
        for _ in range(steps):
            v = pink.solve_ik(configuration, tasks, 0.04, solver="daqp", limits=lim, safety_break=limits)
            configuration.integrate_inplace(v, 0.04)
    return run


def placo_rollout(robot, limits, steps=STEPS, velocity=False, dt=0.04):
    """placo's KinematicsSolver on the same URDF: ``limits`` its joint limits, ``velocity`` its
    velocity limits too (the URDF's, over steps of ``dt`` seconds)."""
    import placo

    wrapper = placo.RobotWrapper(str(robot.urdf_path), placo.Flags.ignore_collisions)
    solver = placo.KinematicsSolver(wrapper)
    solver.mask_fbase(True)
    solver.enable_joint_limits(bool(limits))
    solver.enable_velocity_limits(bool(velocity))
    solver.dt = dt
    q0 = wrapper.state.q.copy()
    tasks = []
    wrapper.update_kinematics()
    for h in robot.hand_names:
        tasks.append(solver.add_position_task(h, wrapper.get_T_world_frame(h)[:3, 3] + np.array([0.06, 0.0, 0.06])))
    solver.add_regularization_task(1e-3)

    def run():
        wrapper.state.q = q0.copy()
        wrapper.update_kinematics()
        for _ in range(steps):
            solver.solve(True)
            wrapper.update_kinematics()
    return run


def under_load(fn, calls=100):
    """Per-call times of fn with a busy-looping process on one core, and the quiet median."""
    quiet = [fn() for _ in range(calls)]
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        loaded = [fn() for _ in range(calls)]
    finally:
        hog.kill()
    return float(np.median(quiet)), float(np.median(loaded)), float(np.percentile(loaded, 90))


def main():
    robot = Robot.hoap2()
    task = load("chess")
    skill = learn(task.demos)
    o = grasp_points(task.scene, task.scene["test"]["positions"][1], robot)
    limits = [JointLimits(robot)]
    fast = reproduce(skill, robot, o, space="joint", constraints=limits, limits=False)
    ref = reproduce(skill, robot, o, solver="daqp", space="joint", constraints=limits, engine="python", limits=False)
    agree = float(np.abs(fast.theta - ref.theta).max())
    active = int((fast.stats["n_active"] > 0).sum())
    dt = float(skill.t[1] - skill.t[0])
    calls = {
        "free": lambda: reproduce(skill, robot, o, space="joint", limits=False),
        "joint limits": lambda: reproduce(skill, robot, o, space="joint", constraints=limits, limits=False),
        "default": lambda: reproduce(skill, robot, o),
    }
    try:
        calls["placo joint limits"] = placo_rollout(robot, True, dt=dt)
        calls["placo joint and velocity limits"] = placo_rollout(robot, True, velocity=True, dt=dt)
        calls["placo free"] = placo_rollout(robot, False, dt=dt)
        placo_missing = None
    except ImportError as exc:
        placo_missing = f"placo unavailable ({exc}; pip install \".[bench]\")"
    loop_before = reference_loop()
    timed = {name: (m / STEPS, p / STEPS) for name, (m, p) in paired_times(calls).items()}  # per step
    loop_after = reference_loop()
    us = {k: (m * 1e6, p * 1e6) for k, (m, p) in timed.items()}
    rows = [
        ("pbdqp reproduce(), compiled analytic step", "none", *us["free"], us["free"][0] * STEPS / 1e3),
        ("pbdqp reproduce(), compiled active-set QP", "joint limits", *us["joint limits"], us["joint limits"][0] * STEPS / 1e3),
        ("pbdqp reproduce(), defaults (compiled active-set QP)", "joint, velocity, acceleration limits", *us["default"],
         us["default"][0] * STEPS / 1e3),
    ]
    daqp_lim = rollout_times(lambda: reproduce(skill, robot, o, solver="daqp", space="joint", constraints=limits, engine="python",
                                               limits=False), repeat=5)
    rows.append(("pbdqp reproduce(), Python steps + daqp", "joint limits", *[v * 1e6 for v in daqp_lim], daqp_lim[0] * STEPS * 1e3))
    for engine in ("auto", "python"):
        for label, kw in (("none", {}), ("joint limits", dict(constraints=limits))):
            controller = Controller(skill, robot, space="joint", engine=engine, limits=False, **kw)

            def ticks():
                theta = controller.reset(o)
                while not controller.done:
                    theta = controller.step(theta)
            where = "compiled step" if controller.engine == "numba" else "Python step"
            m, p = rollout_times(ticks, repeat=30 if engine == "auto" else 10)
            rows.append((f"pbdqp Controller.step, one tick ({controller.solver}, {where})", label, m * 1e6, p * 1e6, m * STEPS * 1e3))
    peers = {}
    for lim in (False, True):
        try:
            m, p = rollout_times(pink_rollout(robot, lim), repeat=5)
        except ImportError as exc:
            m = p = float("nan")
            rows.append((f"pink unavailable ({exc}; pip install \".[bench]\")", "", m, p, m))
        peers[lim] = m
        rows.append(("pink solve_ik (daqp)", "joint limits" if lim else "none", m * 1e6, p * 1e6, m * STEPS * 1e3))
    if placo_missing:
        rows.append((placo_missing, "", float("nan"), float("nan"), float("nan")))
    else:
        for key, label in (("placo free", "none"), ("placo joint limits", "joint limits"),
                           ("placo joint and velocity limits", "joint and velocity limits")):
            rows.append(("placo KinematicsSolver (C++)", label, *us[key], us[key][0] * STEPS / 1e3))
    print(f"machine: {machine()}")
    print(table(("one step of a 99-step rollout", "constraints", "median µs/step", "p90 µs/step", "median ms / rollout"), rows))
    ours_free, ours_lim = timed["free"], timed["joint limits"]
    print(f"\nwith joint limits: pink / pbdqp = {peers[True] / ours_lim[0]:.0f}×; without: pink / pbdqp = {peers[False] / ours_free[0]:.0f}×")
    if not placo_missing:
        print(f"placo / pbdqp, medians of alternating rounds: no limits {timed['placo free'][0] / ours_free[0]:.2f}, "
              f"joint limits {timed['placo joint limits'][0] / ours_lim[0]:.2f}, pbdqp's defaults (joint, velocity, "
              f"acceleration) against placo's joint and velocity limits {timed['placo joint and velocity limits'][0] / timed['default'][0]:.2f}")
    print(f"reference loop just before and after the alternating rounds: {loop_before:.2f} s, {loop_after:.2f} s")
    print(f"compiled constrained rollout vs daqp: max |Δθ| = {agree:.1e} rad; limits active at {active} of {STEPS} steps")

    def one_call():
        t0 = time.perf_counter()
        reproduce(skill, robot, o, space="joint", constraints=limits, limits=False)
        return time.perf_counter() - t0

    quiet, loaded, p90 = under_load(one_call)
    print(table(("single-context reproduce(), joint limits, 100 calls", "ms"),
                [("quiet median", quiet * 1e3), ("one core busy: median", loaded * 1e3), ("one core busy: p90", p90 * 1e3)]))
    print(f"p90 under load / quiet median = {p90 / quiet:.2f}.  Rerun: python benchmarks/peers.py")


if __name__ == "__main__":
    main()

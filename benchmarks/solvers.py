"""Per-step time of every controller backend on the HOAP-2 step problem, beside pink and placo.

Run: python benchmarks/solvers.py   (needs the bench extra: pip install ".[bench]")

The step problems are the real ones of a Chess reproduction (latent space, then joint space with the
torso and right-elbow ranges narrowed so that limits are active). Each backend solves the same
sequence of problems with one Solver object (proxsuite keeps and warm-starts its QP object), and
its error is measured against the analytic (Cholesky) solution of the unconstrained problems, or
against daqp for the constrained ones. The peers solve a comparable hand-position task (both hand
positions, plus a posture task) on the same URDF, one differential-IK step per call.
"""

import time

import numpy as np
import qpsolvers

from _common import table
from pbdqp import Robot, learn, reproduce
from pbdqp.control.metric import targets
from pbdqp.qp import DecisionSpace, JointLimits, Solver, StepProblem, StepState
from pbdqp.qp.tasks import controller_tasks
from pbdqp.qp.lagrange import StepWeights, cholesky_solve
from pbdqp.scenes import grasp_points, load


def step_problems(skill, robot, rep, space, constraints):
    tg = targets(skill)
    decision = DecisionSpace(space, tg.A["theta"], 1e4)
    problem = StepProblem(controller_tasks(decision), constraints)
    out = []
    o = rep.object_position
    for j in range(1, skill.T):
        th = rep.theta[j - 1]
        x, Jt = robot.hands_and_jacobian(th)
        xi = {"theta": tg.A["theta"].T @ (th - tg.mean["theta"]), "x": tg.A["x"].T @ (x - tg.mean["x"]),
              "y": tg.A["y"].T @ (x - o - tg.mean["y"])}
        out.append(problem.qp(StepState(j, th, x, Jt, decision, xi, tg, robot, 0.04, np.zeros(6))))
    return out


def time_backend(name, problems, reference):
    solver = Solver(name)
    times, errors, active = [], [], 0
    for _ in range(3):  # repeat the sequence; keep the last pass (warm caches)
        times, errors, active = [], [], 0
        for qp, u_ref in zip(problems, reference):
            t0 = time.perf_counter()
            sol = solver.solve(qp)
            times.append(time.perf_counter() - t0)
            errors.append(np.abs(sol.u - u_ref).max())
            active += bool(sol.active)
    return np.median(times), np.percentile(times, 90), max(errors), active


def analytic_step_time(skill, robot, o, space):
    """One full controller step: kinematics, the hoisted normal equations, the Cholesky solve."""
    tg = targets(skill)
    consts = StepWeights(tg, DecisionSpace(space, tg.A["theta"], 1e4))
    th = reproduce(skill, robot, o, space=space).theta[40]
    A_th, A_x, A_y = tg.A["theta"], tg.A["x"], tg.A["y"]

    def step(j=41):
        x, Jt = robot.hands_and_jacobian_unchecked(th)
        Mx = consts.hand_map(Jt)
        c1 = tg.xi_hat["theta"][j] - (th - tg.mean["theta"]) @ A_th
        c2 = tg.xi_hat["x"][j] - (x - tg.mean["x"]) @ A_x
        c4 = tg.xi_hat["y"][j] - (x - o - tg.mean["y"]) @ A_y
        P, b = consts.normal_equations(j, Mx, c1, c2, c4)
        return th + consts.S @ cholesky_solve(P, b)

    ts = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(2000):
            step()
        ts.append((time.perf_counter() - t0) / 2000)
    return float(np.median(ts))


def pink_step_time(robot):
    import pink
    from pink.tasks import FrameTask, PostureTask

    q = robot.configuration(robot.rest)
    configuration = pink.Configuration(robot.model, robot.model.createData(), q)
    tasks = [FrameTask(h, position_cost=1.0, orientation_cost=0.0) for h in robot.hand_names] + [PostureTask(cost=1e-3)]
    targets_ = {h: configuration.get_transform_frame_to_world(h).copy() for h in robot.hand_names}
    for task, h in zip(tasks, robot.hand_names):
        T = targets_[h]
        T.translation = T.translation + np.array([0.02, 0.0, 0.02])
        task.set_target(T)
    tasks[-1].set_target(q)
    ts = []
    for _ in range(200):
        t0 = time.perf_counter()
        v = pink.solve_ik(configuration, tasks, 0.04, solver="proxqp")
        configuration.integrate_inplace(v, 0.04)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), float(np.percentile(ts, 90))


def placo_step_time(robot):
    import placo

    wrapper = placo.RobotWrapper(str(robot.urdf_path), placo.Flags.ignore_collisions)
    solver = placo.KinematicsSolver(wrapper)
    solver.mask_fbase(True)
    wrapper.update_kinematics()
    for h in robot.hand_names:
        target = wrapper.get_T_world_frame(h)[:3, 3] + np.array([0.02, 0.0, 0.02])
        solver.add_position_task(h, target)
    solver.add_regularization_task(1e-3)
    ts = []
    for _ in range(200):
        t0 = time.perf_counter()
        solver.solve(True)
        wrapper.update_kinematics()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), float(np.percentile(ts, 90))


def main():
    robot = Robot.hoap2()
    task = load("chess")
    skill = learn(task.demos)
    o = grasp_points(task.scene, task.scene["test"]["positions"][1], robot)
    rep_latent = reproduce(skill, robot, o)
    free = step_problems(skill, robot, rep_latent, "latent", [])
    ref_free = [cholesky_solve(qp.P, -qp.q) for qp in free]
    rep_joint = reproduce(skill, robot, o, space="joint")
    lower, upper = robot.lower.copy(), robot.upper.copy()
    for j in (0, 4):
        span = rep_joint.theta[:, j].max() - rep_joint.theta[:, j].min()
        lower[j], upper[j] = rep_joint.theta[:, j].min() + 0.3 * span, rep_joint.theta[:, j].max() - 0.3 * span
    limits = [JointLimits(lower=lower, upper=upper)]
    rep_lim = reproduce(skill, robot, o, solver="daqp", space="joint", constraints=limits, theta0=np.clip(rep_joint.theta[0], lower, upper))
    limited = step_problems(skill, robot, rep_lim, "joint", limits)
    ref_lim = [Solver("daqp").solve(qp).u for qp in limited]

    rows = []
    backends = ["analytic", "proxsuite"] + sorted(qpsolvers.available_solvers)
    for name in backends:
        m, p90, err, _ = time_backend(name, free, ref_free)
        if name == "analytic":
            rows.append((name, "latent, no limits", m * 1e6, p90 * 1e6, err, "-"))
            continue
        m2, p902, err2, act = time_backend(name, limited, ref_lim)
        rows.append((name, "latent, no limits", m * 1e6, p90 * 1e6, err, "-"))
        rows.append((name, "joint, limits", m2 * 1e6, p902 * 1e6, err2, f"{act}/{len(limited)} steps active"))
    full = analytic_step_time(skill, robot, o, "latent")
    full_joint = analytic_step_time(skill, robot, o, "joint")
    rows.append(("analytic + kinematics, one Python step (pinocchio)", "latent", full * 1e6, float("nan"), 0.0, "-"))
    rows.append(("analytic + kinematics, one Python step (pinocchio)", "joint", full_joint * 1e6, float("nan"), 0.0, "-"))
    for space in ("latent", "joint"):
        reproduce(skill, robot, o, space=space)  # compile / load the kernel
        ts = []
        for _ in range(20):
            t0 = time.perf_counter()
            reproduce(skill, robot, o, space=space)
            ts.append((time.perf_counter() - t0) / (skill.T - 1))
        rows.append(("analytic + kinematics, reproduce() in the compiled kernel, per step", space, float(np.median(ts)) * 1e6,
                     float(np.percentile(ts, 90)) * 1e6, 0.0, "whole call ÷ 99"))
    for name in ("proxsuite", "daqp"):
        for label, kwargs in (("latent, no limits", dict(space="latent")),
                              ("joint, limits", dict(space="joint", constraints=limits, theta0=np.clip(rep_joint.theta[0], lower, upper)))):
            ts = []
            for _ in range(5):
                t0 = time.perf_counter()
                reproduce(skill, robot, o, solver=name, **kwargs)
                ts.append((time.perf_counter() - t0) / (skill.T - 1))
            rows.append((f"{name}: whole QP step in reproduce() (kinematics, build, solve)", label, float(np.median(ts)) * 1e6,
                         float(np.percentile(ts, 90)) * 1e6, float("nan"), "whole call ÷ 99"))
    try:
        pm, pp = pink_step_time(robot)
        rows.append(("pink solve_ik (proxqp), 2 hand positions + posture", "joint", pm * 1e6, pp * 1e6, float("nan"), "peer"))
    except Exception as exc:  # the bench extra may be missing
        rows.append(("pink", f"unavailable: {exc}", float("nan"), float("nan"), float("nan"), "peer"))
    try:
        cm, cp = placo_step_time(robot)
        rows.append(("placo KinematicsSolver.solve (C++), same task", "joint", cm * 1e6, cp * 1e6, float("nan"), "peer"))
    except Exception as exc:
        rows.append(("placo", f"unavailable: {exc}", float("nan"), float("nan"), float("nan"), "peer"))
    print(table(("backend", "problem", "median µs/step", "p90 µs/step", "max error [rad/step]", "note"), rows))
    print("\nerror: largest difference of u from the analytic solution (no limits) or from daqp (limits);")
    print("a step moves the joints by up to ~0.05 rad.  Rerun: python benchmarks/solvers.py")


if __name__ == "__main__":
    main()

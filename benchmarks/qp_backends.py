"""Every QP backend on the step problems pbdqp's controller builds, cold and warm as a controller calls them.

Run: python benchmarks/qp_backends.py

The problems: every step of the default controller (joint space, the robot's joint, velocity and
acceleration limits) on three shipped tasks — chess (HOAP-2, 9 joints), panda_cube (7) and
baxter_box (14) — at the demonstrated centre, from a start 0.3 rad away in every joint (alternating
signs) so that the limits bind while the arm joins the skill: 3 × 99 problems, each taken with
``Controller.step_problem`` (the controller's own problem, built by hand) along the controller's own
daqp trajectory, whose step is the reference u*.

Each backend solves each problem through ``pbdqp.qp.Solver`` (pbdqp's settings, its cost scaling):
**cold**, a fresh Solver per problem; **warm**, one Solver over a task's 99 problems in order (only
proxsuite keeps state between calls — its QP object, warm-started; the others start cold at every
call, as pbdqp calls them). A problem counts as solved when the backend says so and its step is
within 1e-6 of u* (max-abs, radians). Shifted geometric means in qpbenchmark's manner (exp of the
mean log of value + shift, less the shift) with shifts of 1e-5 s for runtime and 1e-9 for the
residuals (this script's choice, stated); residuals as qpsolvers computes them (primal: largest
constraint violation; dual: the KKT stationarity residual), where the backend gives them (qpsolvers
backends). Every backend solves one problem untimed first (imports, numba's cache). The compiled
active set runs inside the rollout kernel; here its Python entry is timed (the numba call plus
pbdqp's wrapper). "analytic" is left out: it refuses inequality constraints. Backends that
qpsolvers lists but this environment lacks (quadprog, highs, qpalm, scs) are not shown.
"""

import warnings

import numpy as np

from _common import machine, table
from pbdqp import Controller, learn
from pbdqp.qp.solvers import Solver, SolverError, available_solvers
from pbdqp.scenes import grasp_points, load

TASKS = ("chess", "panda_cube", "baxter_box")
TOLERANCE = 1e-6


def problems(name):
    """(list of (state, problem, u*)) of every step of the default controller on task ``name``."""
    task = load(name)
    skill, robot = learn(task.demos), task.robot
    o = grasp_points(task.scene, task.scene["object"]["position"], robot)
    start = robot.clip(skill.demos.theta[0, 0] + 0.3 * (-1.0) ** np.arange(robot.n_joints))
    controller = Controller(skill, robot, solver="daqp", engine="python")
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the start lies outside the demonstrated ones: said, expected
        theta = controller.reset(o, theta0=start)
        while not controller.done:
            state, problem = controller.step_problem(theta)
            nxt = controller.step(theta)
            out.append((state, problem, np.linalg.lstsq(state.S, nxt - state.theta, rcond=None)[0]))
            theta = nxt
    return out


def sgm(values, shift):
    values = np.asarray(values, float)
    return float(np.exp(np.mean(np.log(values + shift))) - shift)


def run(backend, sets, warm):
    Solver(backend).solve(sets[0][0][1])  # the same warm-up for every backend: imports, numba's cache load
    times, errors, primal, dual, solved, total = [], [], [], [], 0, 0
    for steps in sets:
        solver = Solver(backend) if warm else None
        for _, problem, reference in steps:
            s = solver if warm else Solver(backend)
            total += 1
            try:
                sol = s.solve(problem)
            except SolverError:
                times.append(float("nan"))
                continue
            times.append(sol.solve_time)
            error = float(np.abs(sol.u - reference).max())
            errors.append(error)
            solved += error <= TOLERANCE
            if np.isfinite(sol.primal_residual):
                primal.append(sol.primal_residual)
                dual.append(sol.dual_residual)
    t = np.array([x for x in times if np.isfinite(x)])
    return {"solved": solved / total, "time_sgm": sgm(t, 1e-5) if t.size else float("nan"),
            "p50": float(np.median(t)) if t.size else float("nan"), "p90": float(np.percentile(t, 90)) if t.size else float("nan"),
            "max": float(t.max()) if t.size else float("nan"), "error": max(errors) if errors else float("nan"),
            "primal": sgm(primal, 1e-9) if primal else None, "dual": sgm(dual, 1e-9) if dual else None}


def main():
    sets = [problems(name) for name in TASKS]
    n = sum(len(s) for s in sets)
    bound = sum(bool(p.G is not None and np.any(p.h - p.G @ u <= 1e-9 * (1 + np.abs(p.h)))) for s in sets for _, p, u in s)
    rows = []
    for backend in [b for b in available_solvers() if b != "analytic"]:
        cold, warm = run(backend, sets, False), run(backend, sets, True)
        rows.append((backend, f"{100 * cold['solved']:.0f} %", f"{1e3 * cold['time_sgm']:.3f}",
                     f"{1e3 * cold['p50']:.3f}", f"{1e3 * cold['p90']:.3f}", f"{1e3 * cold['max']:.2f}",
                     f"{1e3 * warm['p50']:.3f}", f"{1e3 * warm['p90']:.3f}", f"{cold['error']:.1e}",
                     "-" if cold["primal"] is None else f"{cold['primal']:.1e}",
                     "-" if cold["dual"] is None else f"{cold['dual']:.1e}"))
    print(f"{n} step problems ({', '.join(TASKS)}; {bound} with an active limit row at the reference step), "
          f"solved = within {TOLERANCE:g} rad of the reference step:\n")
    print(table(("backend", "solved", "runtime sgm [ms]", "cold p50 [ms]", "cold p90 [ms]", "cold max [ms]",
                 "warm p50 [ms]", "warm p90 [ms]", "largest error [rad]", "primal residual sgm", "dual residual sgm"), rows))
    print(f"\n{machine()}. Rerun: python benchmarks/qp_backends.py")


if __name__ == "__main__":
    main()

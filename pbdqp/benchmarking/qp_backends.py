"""Every QP backend on the step problems pbdqp's controller builds, cold and warm as a controller
calls them, measured in the manner of qpbenchmark (qpsolvers/qpbenchmark).

The problems (:func:`step_problems`): every step of the default controller (joint space, the robot's
joint, velocity and acceleration limits) on a task, taken with
:meth:`pbdqp.Controller.step_problem` along the controller's own daqp trajectory, whose step is the
reference u* of each problem. The comparison (:func:`compare_solvers`): each backend solves each
problem through :class:`pbdqp.qp.Solver` (pbdqp's settings and cost scaling, "default" settings):
**cold**, a fresh Solver per problem; **warm**, one Solver over a task's problems in order (proxsuite
keeps its QP object and warm-starts; the others start every call afresh, as pbdqp calls them).
Every backend first solves one problem untimed (imports, numba's cache). A problem is solved when
the backend says so and its step lies within ``tolerance`` of u* (max-abs, radians). Summaries:
success rate, shifted geometric means (:func:`shifted_geometric_mean`; shifts 1e-5 s for runtime,
1e-9 for residuals and gap), per-step latency p50 / p90 / max cold and warm, the largest error
against u*. ``results.csv`` follows qpbenchmark's columns (``problem, solver, settings, runtime,
found, primal_residual, dual_residual, duality_gap``) then ``start`` (cold or warm) and ``error``.
"""

from __future__ import annotations

import csv
import multiprocessing
import warnings
from dataclasses import dataclass, field

import numpy as np
import qpsolvers
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from tqdm.auto import tqdm

from ..control.controller import Controller
from ..control.horizon import horizon_qp
from ..control.reproduction import reproduce
from ..qp.constraints import HalfSpace
from ..qp.solvers import Solver, SolverError, available_solvers, scaled_cost
from ..util.files import atomic_write
from .problem_files import problem_names
from .settings import backend_settings, check_settings, tolerances

#: Shifts of the shifted geometric means (runtime in seconds; residuals and gap)
RUNTIME_SHIFT = 1e-5
RESIDUAL_SHIFT = 1e-9
#: Radians: a backend's step within this of the reference step is a solved problem
TOLERANCE = 1e-6
#: Seconds: a controller's deadline per step (the table counts the steps that miss it)
DEADLINE = 1e-3
#: Seconds: the time limit per problem of :func:`compare_solvers` (a step problem takes well under a
#: millisecond; the limit only stops a backend that stalls, e.g. proxsuite at 1e-12 on a degenerate step)
TIME_LIMIT = 2.0
#: The columns of :meth:`Comparison.rows`
HEADERS = ("solver", "solved", "valid", "runtime sgm [ms]", "cold p50 [ms]", "cold p90 [ms]", "cold max [ms]", "warm p50 [ms]",
           "warm p90 [ms]", "warm/cold p50", "warm/cold max", "over 1 ms", "largest error [rad]", "vs analytic [rad]",
           "primal residual sgm", "dual residual sgm", "duality gap sgm")
CSV_COLUMNS = ("problem", "solver", "settings", "runtime", "found", "primal_residual", "dual_residual", "duality_gap",
               "start", "error", "analytic_error", "status", "set")
#: The problem families of :meth:`Comparison.picks`, by the suffix of a problem set's name
FAMILIES = {"+horizon": "whole-horizon QPs", "+half-space": "steps with a half-space", "": "steps"}


def percent(fraction: float) -> str:
    """A share as a percentage with one decimal that never rounds a failure away: 3334 of 3348 is
    "99.6 %", 9996 of 10⁴ "99.9 %" (not the 100.0 % rounding gives), 1 of 10⁴ "0.1 %"; exactly all
    "100 %", none "0 %"."""
    if fraction != fraction:
        return "-"
    if fraction >= 1.0:
        return "100 %"
    if fraction <= 0.0:
        return "0 %"
    value = round(100 * fraction, 1)
    value = min(max(value, 0.1), 99.9)
    return f"{value:.1f} %"


def family(set_name: str) -> str:
    """The family of a problem set of :func:`step_problems` and :func:`horizon_problems` by its
    name's suffix (:data:`FAMILIES`)."""
    return next(f for suffix, f in FAMILIES.items() if set_name.endswith(suffix))


def shifted_geometric_mean(values, shift: float) -> float:
    """exp(mean(log(v + shift))) − shift of the finite values (nan when there is none)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if not v.size:
        return float("nan")
    mean = float(np.exp(np.mean(np.log(v + shift))) - shift)
    return max(mean, 0.0) if v.min() >= 0 else mean  # of values ≥ 0: ≥ 0 (exp∘log can round 1e-9 − 1e-9 below)


def away_start(skill, robot, away: float) -> np.ndarray | None:
    """A start posture ``away`` radians from the first demonstration's in every joint, alternating
    signs, clipped into the joint limits (None for 0: the learned start)."""
    if away == 0:
        return None
    return robot.clip(skill.demos.theta[0, 0] + away * (-1.0) ** np.arange(robot.n_joints))


def uninstalled_backends() -> list[str]:
    """The QP backends qpsolvers knows (its ``qpsolvers.solvers.<name>_solve_qp`` functions) that are
    not installed here: what a comparison on this machine leaves out."""
    import qpsolvers.solvers as known

    return sorted(n[:-len("_solve_qp")] for n in dir(known) if n.endswith("_solve_qp") and getattr(known, n) is None)


def check_solvers(solvers) -> list[str]:
    """The backends to compare: ``solvers`` (names), or every installed one but "analytic" (it
    refuses inequality constraints) for None; a ValueError names an unknown or uninstalled one."""
    names = [s for s in available_solvers() if s != "analytic"] if solvers is None else list(solvers)
    if not names:
        raise ValueError(f"no solver named; available: {', '.join(available_solvers())}")
    unknown = [s for s in names if s not in available_solvers()]
    if unknown:
        raise ValueError(f"unknown or uninstalled solver(s) {', '.join(unknown)}; available: {', '.join(available_solvers())}")
    return names


def step_problems(skill, robot, object_position, theta0=None, frames=None, constraints=(), space: str = "joint") -> list:
    """[(state, problem, u*)] of every step of the default controller from ``theta0`` (default: the
    learned start) towards ``object_position`` (``frames``: a task-parameterized skill's poses), along
    the controller's own daqp trajectory; ``constraints`` kept beside the robot's limits (e.g. a
    scene's obstacles and self-collision, :class:`pbdqp.qp.Collisions`), ``space`` the decision space."""
    controller = Controller(skill, robot, solver="daqp", engine="python", constraints=constraints, space=space)
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a start or a context outside the demonstrations is said by the caller
        theta = controller.reset(object_position, theta0=theta0, frames=frames)
        while not controller.done:
            state, problem = controller.step_problem(theta)
            nxt = controller.step(theta)
            out.append((state, problem, np.linalg.lstsq(state.S, nxt - state.theta, rcond=None)[0]))
            theta = nxt
    return out


def crossing_half_space(skill, robot, object_position, theta0=None, frames=None, hand: int = 0, reach: float = 0.7):
    """A plane across ``hand``'s path that the default controller's motion meets: with d the hand's
    farthest displacement from its start on the reproduction from ``theta0`` and n = d / ‖d‖, the
    half-space −nᵀx ≥ −nᵀx_0 − ``reach`` ‖d‖ (:class:`pbdqp.qp.HalfSpace`): the hand may go only
    ``reach`` of the way, so the plane's row is active along the far part of the motion and the
    start is inside. None when the hand moves less than 1 cm."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a start or a context outside the demonstrations is said by the caller
        x = reproduce(skill, robot, object_position, theta0=theta0, frames=frames).x[:, 3 * hand:3 * hand + 3]
    d = x - x[0]
    far = d[int(np.argmax(np.linalg.norm(d, axis=1)))]
    length = float(np.linalg.norm(far))
    if length < 0.01:
        return None
    n = far / length
    return HalfSpace(robot.hand_names[hand], -n, float(-n @ x[0] - reach * length))


#: The reference of a whole-horizon QP: daqp (an exact dual active-set method, as for ``--problems``;
#: clarabel at 1e-11 stopped 3e-5 rad from the solution daqp, the compiled active set, osqp and piqp agree on)
HORIZON_REFERENCE = ("daqp", {})
#: The suffix of a problem set's name that holds whole-horizon QPs (its own table)
HORIZON = "+horizon"


def horizon_problems(skill, robot, object_position, theta0=None, frames=None, constraints=(), space: str = "joint") -> list:
    """[(None, problem, u*)]: the whole-horizon QP of :func:`pbdqp.optimize_trajectory` from the
    greedy reproduction (:func:`pbdqp.control.horizon.horizon_qp`: (N − 1) n_u unknowns, P banded,
    the constraints of every step as sparse rows), u* its solution by :data:`HORIZON_REFERENCE`
    (a SolverError when that finds none)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a start or a context outside the demonstrations is said by the caller
        problem = horizon_qp(skill, robot, object_position, constraints=constraints, space=space, theta0=theta0, frames=frames)
    name, settings = HORIZON_REFERENCE
    return [(None, problem, np.asarray(Solver(name, settings=settings).solve(problem).u, float))]


@dataclass
class Comparison:
    """``results``: one dict per (problem, solver, start) in :data:`CSV_COLUMNS`; ``solvers`` in order."""

    results: list = field(default_factory=list)
    solvers: list = field(default_factory=list)
    tolerance: float = TOLERANCE
    settings: list = field(default_factory=lambda: ["default"])
    #: problem set → its family (:func:`family`; a folder's problems: the folder's name)
    families: dict = field(default_factory=dict)

    def summary(self, settings: str = "default", horizon: bool = False) -> list[dict]:
        """Per solver, in ``settings``: solved (fraction, cold), valid (the fraction found with the
        residuals and gap below qpbenchmark's tolerances of the settings; NaN without qpbenchmark),
        runtime shifted geometric mean, cold and warm p50 / p90 / max latency (seconds), the steps
        past :data:`DEADLINE`, the largest error and the largest distance to the analytic step
        (radians), the residuals' and gap's shifted geometric means (cold); over the step problems,
        or with ``horizon`` over the whole-horizon QPs (the sets whose name ends in :data:`HORIZON`)."""
        out = []
        tol = tolerances(settings)
        for name in self.solvers:
            row = {"solver": name, "settings": settings}
            for start in ("cold", "warm"):
                rs = [r for r in self.results if r["solver"] == name and r["start"] == start and r["settings"] == settings
                      and r["set"].endswith(HORIZON) == horizon]
                t = np.array([r["runtime"] for r in rs if r["found"]], float)
                row[start] = {"p50": float(np.median(t)) if t.size else float("nan"),
                              "p90": float(np.percentile(t, 90)) if t.size else float("nan"),
                              "max": float(t.max()) if t.size else float("nan")}
                row[start]["over"] = sum(not (r["runtime"] <= DEADLINE) for r in rs)  # not found: a miss too
                if start == "cold":
                    row["solved"] = sum(map(self.solved, rs)) / max(len(rs), 1)
                    row["valid"] = float("nan") if tol is None else sum(
                        r["found"] and all(r[k] < t for k, t in zip(("primal_residual", "dual_residual", "duality_gap"), tol))
                        for r in rs) / max(len(rs), 1)
                    row["runtime"] = shifted_geometric_mean([r["runtime"] for r in rs], RUNTIME_SHIFT)
                    row["error"] = max((r["error"] for r in rs if r["found"]), default=float("nan"))
                    row["analytic"] = max((r["analytic_error"] for r in rs if r["found"] and np.isfinite(r["analytic_error"])),
                                          default=float("nan"))
                    for key in ("primal_residual", "dual_residual", "duality_gap"):
                        row[key] = shifted_geometric_mean([r[key] for r in rs], RESIDUAL_SHIFT)
            out.append(row)
        return out

    def headers(self, settings: str = "default") -> tuple:
        """:data:`HEADERS`, without "valid" when qpbenchmark is not there to give its tolerances."""
        return HEADERS if tolerances(settings) is not None else tuple(h for h in HEADERS if h != "valid")

    def rows(self, settings: str = "default", horizon: bool = False) -> list[tuple]:
        """The table of :meth:`headers`, one row per solver from :meth:`summary` (milliseconds, radians;
        "over 1 ms" cold / warm steps past :data:`DEADLINE`; shares by :func:`percent`)."""
        valid = tolerances(settings) is not None
        return [(r["solver"], percent(r["solved"])) + ((percent(r["valid"]),) if valid else ()) + (
                 f"{1e3 * r['runtime']:.3f}", f"{1e3 * r['cold']['p50']:.3f}",
                 f"{1e3 * r['cold']['p90']:.3f}", f"{1e3 * r['cold']['max']:.2f}", f"{1e3 * r['warm']['p50']:.3f}",
                 f"{1e3 * r['warm']['p90']:.3f}", f"{r['warm']['p50'] / r['cold']['p50']:.2f}",
                 f"{r['warm']['max'] / r['cold']['max']:.2f}", f"{r['cold']['over']} / {r['warm']['over']}",
                 f"{r['error']:.1e}", f"{r['analytic']:.1e}", f"{r['primal_residual']:.1e}",
                 f"{r['dual_residual']:.1e}", f"{r['duality_gap']:.1e}") for r in self.summary(settings, horizon)]

    def solved(self, row: dict) -> bool:
        """Whether a result row is a solved problem: found, and within :attr:`tolerance` of the reference."""
        return bool(row["found"]) and row["error"] <= self.tolerance

    def failures(self, settings: str = "default") -> dict:
        """solver → {status: count} of its rows (cold and warm) in ``settings`` that are not solved:
        the backend's own status where it found nothing (a time limit, an exception, "found no
        solution"), "beyond TOL rad of the reference" where it found a step too far off."""
        out = {name: {} for name in self.solvers}
        for r in self.results:
            if r["settings"] != settings or self.solved(r):
                continue
            why = r["status"] if not r["found"] else f"found, beyond {self.tolerance:g} rad of the reference"
            out[r["solver"]][why] = out[r["solver"]].get(why, 0) + 1
        return out

    def picks(self, settings: str = "default") -> list[dict]:
        """Per problem family (:attr:`families`): its problem count and the backends ranked for it —
        those that solved every problem (cold and warm) first, fastest first by the cold runtime's
        shifted geometric mean (qpbenchmark's ranking), then the others by their share solved:
        dicts of family, problems, and ranked [(solver, share solved, runtime sgm in seconds)]."""
        out = []
        for fam in dict.fromkeys(self.families.values()):
            sets = {k for k, f in self.families.items() if f == fam}
            ranked = []
            for name in self.solvers:
                rs = [r for r in self.results if r["solver"] == name and r["settings"] == settings and r["set"] in sets]
                if rs:
                    share = sum(map(self.solved, rs)) / len(rs)
                    sgm = shifted_geometric_mean([r["runtime"] for r in rs if r["start"] == "cold"], RUNTIME_SHIFT)
                    ranked.append((name, share, sgm))
            ranked.sort(key=lambda t: (0, 0.0, t[2]) if t[1] == 1.0 else (1, -t[1], t[2]))
            n = len({r["problem"] for r in self.results if r["set"] in sets})
            out.append({"family": fam, "problems": n, "ranked": ranked})
        return out

    def plot(self, path):
        """The per-problem latencies of every backend, cold and warm (:func:`pbdqp.viz.figures.latency_profile`): a PNG."""
        from ..viz.figures import latency_profile

        return latency_profile(self.results, self.solvers, path)

    def write_csv(self, path) -> None:
        """results.csv: qpbenchmark's columns, then ``start`` and ``error`` (written atomically)."""
        with atomic_write(path, newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
            writer.writeheader()
            for r in self.results:
                writer.writerow({k: r.get(k, "") for k in CSV_COLUMNS})


def residuals(problem, u, sol) -> tuple:
    """(primal residual, dual residual, duality gap) of a backend's step u with its multipliers, by
    qpsolvers' ``Solution`` methods on the problem as written to ``problems/`` (:func:`pbdqp.qp.solvers.scaled_cost`,
    as pbdqp's Solver hands it to every backend): one definition for every backend, the one
    qpbenchmark uses. The backend's own values where it gives no inequality multipliers, or where
    the problem has equalities or bounds (not every backend keeps those multipliers)."""
    if (sol.z is None and problem.G is not None) or problem.A is not None or problem.lb is not None or problem.ub is not None:
        return sol.primal_residual, sol.dual_residual, sol.duality_gap
    scaled, scale = scaled_cost(problem)
    z = None if sol.z is None else np.asarray(sol.z, float) / scale
    out = qpsolvers.Solution(scaled, found=True, x=u, z=z)
    return float(out.primal_residual()), float(out.dual_residual()), float(out.duality_gap())


def unconstrained_step(problem, reference, tol: float = 1e-7):
    """The closed form −P⁻¹q of a step problem where no inequality row is active at ``reference``
    (so that it is the QP's minimiser; None where one is, or with equalities)."""
    if problem.A is not None:
        return None
    if problem.G is not None and np.any(problem.h - problem.G @ reference <= tol * (1 + np.abs(problem.h))):
        return None
    return spla.spsolve(problem.P.tocsc(), -problem.q) if sp.issparse(problem.P) else np.linalg.solve(problem.P, -problem.q)


def compare_solvers(problem_sets: dict, solvers=None, tolerance: float = TOLERANCE, progress: bool = True,
                    settings=None, time_limit: float | None = TIME_LIMIT) -> Comparison:
    """Solve every problem of ``problem_sets`` (name → list of (state, problem, u*), e.g. from
    :func:`step_problems`) with every backend in ``solvers`` (:func:`check_solvers`; default: every
    installed one but "analytic", which refuses inequality constraints), cold and warm (module docstring),
    in each of ``settings`` (:mod:`pbdqp.benchmarking.settings`: qpbenchmark's parameters per
    backend; default ["default"]).
    A backend that raises or returns no solution fails that problem (its status kept), one that
    returns a wrong step fails it by its error; the comparison goes on. With a ``time_limit``
    (seconds; None: none) each backend's series runs in a child process (forked: nothing is
    imported or copied again), and a problem not answered within it — or whose solve ends the
    process (a crash) — fails with the status saying so; the series goes on in a new process from
    the next problem (a warm series then starts afresh). Where no constraint row is active at the
    reference, the QP's minimiser is the unconstrained one: ``analytic_error`` is the step's distance
    to the closed form −P⁻¹q there (NaN elsewhere)."""
    names = check_solvers(solvers)
    settings = check_settings(settings)
    if not problem_sets or not any(problem_sets.values()):
        raise ValueError("no step problems to compare the solvers on")
    constrained = sum(p.G is not None or p.A is not None or p.lb is not None or p.ub is not None
                      for steps in problem_sets.values() for _, p, _ in steps)
    if "analytic" in names and constrained:
        raise ValueError(f"the solver analytic (the closed form −P⁻¹q) takes no constraint, and {constrained} of the "
                         f"{sum(map(len, problem_sets.values()))} problems have some; leave it out of the solvers")
    if time_limit is not None and not time_limit > 0:
        raise ValueError(f"time_limit must be > 0 seconds or None, got {time_limit}")
    if time_limit is not None and "fork" not in multiprocessing.get_all_start_methods():
        warnings.warn("this platform cannot fork a process: the backends run without a time limit", UserWarning, stacklevel=2)
        time_limit = None
    families = {task: task if getattr(steps, "files", None) is not None else family(task) for task, steps in problem_sets.items()}
    out = Comparison(solvers=names, tolerance=tolerance, settings=settings, families=families)
    jobs = [(task, name, problem, reference, unconstrained_step(problem, reference))  # the closed form once per problem
            for task, steps in problem_sets.items()
            for name, (_, problem, reference) in zip(problem_names(task, steps), steps)]
    smallest = min((job[2] for job in jobs), key=lambda problem: len(problem.q))
    bar = tqdm(total=2 * len(names) * len(settings) * len(jobs), desc="solving", unit="problem", disable=not progress)

    def take(row):
        out.results.append(row)
        bar.update()

    for name, chosen in ((n, c) for c in settings for n in names):
        params = backend_settings(name, chosen)
        try:
            Solver(name, settings=params).solve(smallest)  # the same warm-up for every backend (untimed, no time limit: the smallest)
        except Exception:  # noqa: BLE001 (a failing backend is recorded problem by problem below)
            pass
        for start in ("cold", "warm"):
            series = (name, chosen, params, start)
            if time_limit is None:
                for row in _series(jobs, 0, *series):
                    take(row)
            else:
                _series_in_processes(jobs, series, time_limit, take)
    bar.close()
    return out


def _series(jobs, first: int, name: str, chosen: str, params: dict, start: str):
    """The rows of one backend's series over ``jobs`` (set, problem name, problem, u*, the closed-form
    step or None) from ``first`` on: cold, a fresh Solver per problem; warm, one Solver per task, its
    problems in order."""
    kept = {}
    for task, problem_id, problem, reference, free in jobs[first:]:
        solver = kept.setdefault(task, Solver(name, settings=params)) if start == "warm" else Solver(name, settings=params)
        row = _row_head(task, problem_id, name, chosen, start)
        try:
            sol = solver.solve(problem)
            u = np.asarray(sol.u, float)
            if u.shape != reference.shape:
                raise SolverError(f"a step of shape {u.shape} for {reference.shape} unknowns")
            primal, dual, gap = residuals(problem, u, sol)
            row.update(runtime=sol.solve_time, found=True, primal_residual=primal, dual_residual=dual,
                       duality_gap=gap, error=float(np.abs(u - reference).max()), status=sol.status,
                       analytic_error=float(np.abs(u - free).max()) if free is not None else float("nan"))
        except Exception as exc:  # noqa: BLE001 (a backend's own failure fails the problem, not the comparison)
            row.update(failed_row(f"{type(exc).__name__}: {exc}"))
        yield row


def _row_head(task: str, problem: str, name: str, chosen: str, start: str) -> dict:
    """The naming columns of one (problem, solver, settings, start) row: the problem by its file's
    stem (:func:`~pbdqp.benchmarking.problem_files.problem_names`, as qpbenchmark names it), its set."""
    return {"problem": problem, "solver": name, "settings": chosen, "start": start, "set": task}


def failed_row(status: str, runtime: float = float("nan")) -> dict:
    """The measured columns of a problem that was not solved."""
    return {"runtime": runtime, "found": False, "primal_residual": float("nan"), "dual_residual": float("nan"),
            "duality_gap": float("nan"), "error": float("nan"), "analytic_error": float("nan"), "status": status}


def _series_child(jobs, first, series, conn) -> None:
    """A child process's share of a series: every row from ``first`` on, sent as it is made."""
    for row in _series(jobs, first, *series):
        conn.send(row)
    conn.close()


def _series_in_processes(jobs, series, time_limit: float, take) -> None:
    """One series (:func:`_series`) in forked children, each problem given ``time_limit`` seconds:
    a problem not answered in time, or whose solve ends the child, is a failed row and the next
    child starts from the problem after it."""
    fork = multiprocessing.get_context("fork")
    k = 0
    while k < len(jobs):
        receive, send = fork.Pipe(duplex=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # 3.12+: fork of a process with threads (tqdm's monitor)
            child = fork.Process(target=_series_child, args=(jobs, k, series, send), daemon=True)
            child.start()
        send.close()
        while k < len(jobs):
            head = _row_head(*jobs[k][:2], series[0], series[1], series[3])
            if not receive.poll(time_limit):
                child.kill()
                take({**head, **failed_row(f"time limit: no answer within {time_limit:g} s", runtime=time_limit)})
                k += 1
                break
            try:
                take(receive.recv())
            except EOFError:  # the child ended while solving problem k
                child.join()
                take({**head, **failed_row(f"the backend ended its process (exit code {child.exitcode})")})
                k += 1
                break
            k += 1
        child.join()
        receive.close()



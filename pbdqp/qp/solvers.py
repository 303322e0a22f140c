"""QP backends for the step problem: the analytic Cholesky solve, proxsuite kept across steps, and
every solver that qpsolvers finds installed (DESIGN.md §2)."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import qpsolvers
from qpsolvers.warnings import SparseConversionWarning

from ..rollout import cholesky_solve

#: Settings under which each qpsolvers backend returns the analytic solution to 1e-6 relative.
DEFAULT_SETTINGS = {
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": False, "max_iter": 100000, "verbose": False},
    "proxqp": {"eps_abs": 1e-12, "eps_rel": 0.0},
    "piqp": {"eps_abs": 1e-12, "eps_rel": 1e-12},
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "proxsuite": {"eps_abs": 1e-12, "eps_rel": 0.0},
}


#: qpsolvers hands unconstrained problems of these backends to SciPy's LSQR instead of the solver
#: (qpsolvers.solve_unconstrained); pbdqp gives them a vacuous box |u| ≤ VACUOUS_BOUND so that the
#: named solver really solves the problem.
LSQR_SHORTCUT = {"clarabel", "scs", "mosek", "qtqp", "jaxopt_osqp"}
VACUOUS_BOUND = 1e6


class SolverError(ValueError):
    """A QP could not be solved (infeasible, or the solver failed); the message names why."""


class InfeasibleStepError(SolverError):
    """The constraint set of a controller step is infeasible (or the solver failed at that step)."""


def available_solvers() -> list[str]:
    """"analytic", "proxsuite" and every name in ``qpsolvers.available_solvers``."""
    return ["analytic", "proxsuite"] + sorted(qpsolvers.available_solvers)


@dataclass
class StepSolution:
    """What a backend returns for one step.

    Attributes
    ----------
    u : (n_u,) solution; status : str; found : bool; iterations : int (0 when not reported)
    solve_time : float, seconds (wall time of the backend call)
    active : list of str, names of the constraints with an active row (|G u − h| ≤ tol)
    z : (n_in,) inequality multipliers, when the backend gives them
    primal_residual, dual_residual : float (nan when not computed)
    """

    u: np.ndarray
    status: str
    found: bool
    iterations: int = 0
    solve_time: float = 0.0
    active: list = field(default_factory=list)
    z: np.ndarray | None = None
    primal_residual: float = float("nan")
    dual_residual: float = float("nan")
    solver: str = ""


def _active(problem, u, tol=1e-7) -> list[str]:
    if problem.G is None:
        return []
    slack = problem.h - problem.G @ u
    names = []
    for name, start, stop in getattr(problem, "constraint_rows", [("G", 0, len(problem.h))]):
        if np.any(slack[start:stop] <= tol * (1 + np.abs(problem.h[start:stop]))):
            names.append(name)
    return names


class Solver:
    """A QP backend used step after step (it may keep state, e.g. proxsuite's warm-started QP object).

    Parameters
    ----------
    name : "analytic", "proxsuite", or a name in ``qpsolvers.available_solvers``
    fallback : optional backend name tried when this one fails (the switch is reported in the status)
    **settings : passed to the backend (defaults in :data:`DEFAULT_SETTINGS`)
    """

    def __init__(self, name: str = "analytic", fallback: str | None = None, **settings):
        if name not in available_solvers():
            raise ValueError(f"unknown or uninstalled solver {name!r}; available: {', '.join(available_solvers())}")
        self.name = name
        self.settings = {**DEFAULT_SETTINGS.get(name, {}), **settings}
        self.fallback = None if fallback is None else Solver(fallback)
        self._qp = None
        self._dims = None

    def solve(self, problem: qpsolvers.Problem) -> StepSolution:
        """Solve one ``qpsolvers.Problem``; raise :class:`SolverError` if no solution is found."""
        start = time.perf_counter()
        if self.name == "analytic":
            sol = self._analytic(problem)
        else:
            # The learned weights span many orders of magnitude; dividing the cost by its largest
            # diagonal entry leaves the minimiser unchanged and puts the backends' tolerances on a
            # common scale. Multipliers are scaled back.
            scale = float(np.abs(problem.P.diagonal()).max()) or 1.0
            if self.name == "proxsuite":
                sol = self._proxsuite(problem.P / scale, problem.q / scale, problem.G, problem.h, problem.A, problem.b,
                                      problem.lb, problem.ub)
            else:
                sol = self._qpsolvers(qpsolvers.Problem(problem.P / scale, problem.q / scale, problem.G, problem.h,
                                                        problem.A, problem.b, problem.lb, problem.ub))
            if sol.z is not None:
                sol.z = sol.z * scale
        sol.solve_time = time.perf_counter() - start
        sol.solver = self.name
        if not sol.found or not np.isfinite(sol.u).all():
            if self.fallback is not None:
                alt = self.fallback.solve(problem)
                alt.status = f"{self.name} failed ({sol.status}); fallback {alt.solver}: {alt.status}"
                return alt
            raise SolverError(f"solver {self.name!r} found no solution (status: {sol.status})")
        sol.active = _active(problem, sol.u)
        return sol

    # -------------------------------------------------------------- backends
    def _analytic(self, problem) -> StepSolution:
        if problem.G is not None or problem.A is not None or problem.lb is not None or problem.ub is not None:
            raise ValueError("the analytic solver handles no constraints (it is the paper's closed form); "
                             "use a QP solver such as 'proxsuite' or one of qpsolvers.available_solvers")
        try:
            u = cholesky_solve(problem.P, -problem.q)
        except ValueError:
            return StepSolution(np.full(len(problem.q), np.nan), "P is not positive definite", False)
        return StepSolution(u, "solved", True, iterations=1)

    def _qpsolvers(self, problem) -> StepSolution:
        if self.name in LSQR_SHORTCUT and problem.is_unconstrained:
            n = len(problem.q)
            problem = qpsolvers.Problem(problem.P, problem.q, lb=np.full(n, -VACUOUS_BOUND), ub=np.full(n, VACUOUS_BOUND))
        try:
            with warnings.catch_warnings(record=True) as caught:
                # qpsolvers converts dense matrices for sparse backends, osqp announces a change of
                # default, backends warn on non-convergence: one warning per step would be a storm,
                # so they go into the step's status instead
                warnings.simplefilter("always")
                sol = qpsolvers.solve_problem(problem, solver=self.name, **self.settings)
        except Exception as exc:  # a backend may raise on infeasible or ill-posed input
            return StepSolution(np.full(len(problem.q), np.nan), f"{type(exc).__name__}: {exc}", False)
        notes = sorted({str(w.message) for w in caught if not issubclass(w.category, (SparseConversionWarning, PendingDeprecationWarning))})
        found = bool(sol.found) and sol.x is not None
        u = np.asarray(sol.x, dtype=float) if sol.x is not None else np.full(len(problem.q), np.nan)
        iters = 0
        extras = sol.extras or {}
        info = extras.get("info")
        for key in ("iter", "iterations", "iter_count"):
            if info is not None and hasattr(info, key):
                iters = int(getattr(info, key))
        status = ("solved" if found else "not found") + ("" if not notes else " (" + "; ".join(notes) + ")")
        out = StepSolution(u, status, found, iterations=iters,
                           z=None if sol.z is None else np.asarray(sol.z))
        if found:
            out.primal_residual = float(sol.primal_residual())
            out.dual_residual = float(sol.dual_residual())
        return out

    def _proxsuite(self, P, q, G, h, A, b, lb=None, ub=None) -> StepSolution:
        import proxsuite

        if lb is not None or ub is not None:  # bounds as rows of G u ≤ h
            n = len(q)
            rows, rhs = ([G] if G is not None else []), ([h] if h is not None else [])
            if ub is not None:
                rows.append(np.eye(n))
                rhs.append(ub)
            if lb is not None:
                rows.append(-np.eye(n))
                rhs.append(-lb)
            G, h = np.vstack(rows), np.concatenate(rhs)
        n = len(q)
        n_eq = 0 if A is None else A.shape[0]
        n_in = 0 if G is None else G.shape[0]
        l = None if G is None else np.full(n_in, -1e20)
        dims = (n, n_eq, n_in)
        if self._qp is None or self._dims != dims:
            self._qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in)
            self._qp.settings.eps_abs = self.settings["eps_abs"]
            self._qp.settings.eps_rel = self.settings["eps_rel"]
            self._qp.settings.verbose = False
            self._qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qp.init(P, q, A, b, G, l, h)
            self._dims = dims
            self._solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        else:
            self._qp.update(H=P, g=q, A=A, b=b, C=G, l=l, u=h)
        self._qp.solve()
        res = self._qp.results
        found = res.info.status == self._solved
        status = res.info.status.name
        out = StepSolution(np.array(res.x), status, found, iterations=int(res.info.iter),
                           z=None if n_in == 0 else np.array(res.z))
        out.primal_residual = float(res.info.pri_res)
        out.dual_residual = float(res.info.dua_res)
        return out


def solve(problem: qpsolvers.Problem, solver: str = "analytic", **settings) -> StepSolution:
    """Solve one step problem with a named backend (a fresh :class:`Solver`; use a Solver to keep state)."""
    return Solver(solver, **settings).solve(problem)

"""Every solver that qpsolvers finds installed (osqp, proxqp, daqp, clarabel, piqp, quadprog, ...),
through ``qpsolvers.solve_problem``: one backend class, one instance per solver name."""

from __future__ import annotations

import warnings

import numpy as np
import qpsolvers
from qpsolvers.warnings import SparseConversionWarning

from .base import Backend, StepSolution, not_found

#: Settings under which each qpsolvers backend returns the analytic solution to 1e-6 relative.
SETTINGS = {
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": False, "max_iter": 100000, "verbose": False},
    "proxqp": {"eps_abs": 1e-12, "eps_rel": 0.0},
    "piqp": {"eps_abs": 1e-12, "eps_rel": 1e-12},
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "daqp": {"primal_tol": 1e-12},  # its default 1e-6 leaves rows violated by up to a micro-radian
}

#: qpsolvers hands unconstrained problems of these backends to SciPy's LSQR instead of the solver
#: (qpsolvers.solve_unconstrained); pbdqp gives them a vacuous box |u| ≤ VACUOUS_BOUND so that the
#: named solver really solves the problem.
LSQR_SHORTCUT = {"clarabel", "scs", "mosek", "qtqp", "jaxopt_osqp"}
VACUOUS_BOUND = 1e6

#: The settings each backend documents (qpsolvers passes them through); "verbose" is qpsolvers' own.
_OSQP = {"rho", "sigma", "scaling", "adaptive_rho", "adaptive_rho_interval", "adaptive_rho_tolerance",
         "adaptive_rho_fraction", "max_iter", "eps_abs", "eps_rel", "eps_prim_inf", "eps_dual_inf", "alpha",
         "linsys_solver", "delta", "polishing", "polish_refine_iter", "verbose", "scaled_termination",
         "check_termination", "check_dualgap", "warm_starting", "time_limit", "rho_is_vec", "device",
         "allocate_solution", "cg_max_iter", "cg_tol_reduction", "cg_tol_fraction", "cg_precond", "profiler_level"}
_DAQP = {"iter_limit", "primal_tol", "dual_tol", "zero_tol", "pivot_tol", "progress_tol", "cycle_tol", "eps_prox",
         "eta_prox", "rho_soft", "rel_subopt", "abs_subopt", "sing_tol", "refactor_tol", "time_limit",
         "eq_reduction", "presolve", "verbose"}


def _attributes(obj) -> set:
    return {n for n in dir(obj) if not n.startswith("_") and not callable(getattr(obj, n))} | {"verbose"}


def accepted_settings(name: str):
    """The setting names backend ``name`` takes, or None when pbdqp cannot tell (unchecked)."""
    if name == "osqp":
        return set(_OSQP)
    if name == "daqp":
        return set(_DAQP)
    if name == "clarabel":
        import clarabel
        return _attributes(clarabel.DefaultSettings())
    if name == "piqp":
        import piqp
        return _attributes(piqp.DenseSolver().settings)
    if name == "proxqp":
        import proxsuite
        return _attributes(proxsuite.proxqp.dense.QP(1, 0, 0).settings)
    return None


class QpsolversBackend(Backend):
    """One solver of ``qpsolvers.available_solvers``, called through ``qpsolvers.solve_problem``.

    Errors: qpsolvers re-raises every backend failure as ``qpsolvers.QPError``; that (and only
    that) becomes a step without solution. Anything else is a bug and propagates.
    """

    def __init__(self, name: str):
        self.name = name
        self.defaults = dict(SETTINGS.get(name, {}))

    def accepts(self):
        return accepted_settings(self.name)

    def solve(self, problem, settings: dict) -> StepSolution:
        if self.name in LSQR_SHORTCUT and problem.is_unconstrained:
            n = len(problem.q)
            problem = qpsolvers.Problem(problem.P, problem.q, lb=np.full(n, -VACUOUS_BOUND), ub=np.full(n, VACUOUS_BOUND))
        try:
            with warnings.catch_warnings(record=True) as caught:
                # qpsolvers converts dense matrices for sparse backends, osqp announces a change of
                # default, backends warn on non-convergence: one warning per step would be a storm,
                # so they go into the step's status instead
                warnings.simplefilter("always")
                sol = qpsolvers.solve_problem(problem, solver=self.name, **settings)
        except qpsolvers.QPError as exc:
            return not_found(len(problem.q), f"{type(exc).__name__}: {exc}")
        quiet = (SparseConversionWarning, PendingDeprecationWarning)
        notes = sorted({str(w.message) for w in caught if not issubclass(w.category, quiet)}) if caught else ()
        x = sol.x
        found = x is not None and bool(sol.found)
        iters = 0
        info = sol.extras.get("info") if sol.extras else None
        if info is not None:
            for key in ("iter", "iterations", "iter_count"):
                if hasattr(info, key):
                    iters = int(getattr(info, key))
        status = ("solved" if found else "not found") + ("" if not notes else " (" + "; ".join(notes) + ")")
        return StepSolution(np.asarray(x, dtype=float) if found else np.full(len(problem.q), np.nan), status, found, iters,
                            z=None if sol.z is None else np.asarray(sol.z), qp_solution=sol if found else None)

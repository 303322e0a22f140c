"""QP backends for the step problem, one file each behind one signature (:class:`base.Backend`),
and the registry that names them: ``"analytic"`` (the paper's closed form), ``"proxsuite"``
(dense proxQP kept across steps) and every solver in ``qpsolvers.available_solvers``.

:class:`Solver` is what the controller holds: a backend by name, its settings, an optional
fallback, the common cost scaling, timing and the active set.
"""

from __future__ import annotations

import time

import numpy as np
import qpsolvers

from ...errors import InfeasibleStepError, SolverError
from ...kinematics import compiled
from ...util.on_read import OnRead
from .analytic import AnalyticBackend
from .base import Backend, StepSolution, active_constraints
from .proxsuite_ import ProxsuiteBackend
from .qpsolvers_ import QpsolversBackend

#: name → a function that makes a fresh backend (a backend may keep state, so each Solver has its own)
REGISTRY = {"analytic": AnalyticBackend, "proxsuite": ProxsuiteBackend}
if compiled.available():
    from .active_set import ActiveSetBackend

    REGISTRY["active_set"] = ActiveSetBackend
for _name in sorted(qpsolvers.available_solvers):
    REGISTRY.setdefault(_name, lambda _n=_name: QpsolversBackend(_n))

#: The default settings of every registered backend.
DEFAULT_SETTINGS = {name: dict(make().defaults) for name, make in REGISTRY.items() if make().defaults}


def available_solvers() -> list[str]:
    """"analytic", "proxsuite", "active_set" (compiled, with numba) and every name in
    ``qpsolvers.available_solvers``."""
    return list(REGISTRY)


def scaled_cost(problem: qpsolvers.Problem) -> tuple:
    """(the problem with its cost divided by its largest diagonal entry, that entry): what
    :class:`Solver` hands a scaled backend. The learned weights span many orders of magnitude;
    the division leaves the minimiser unchanged and puts the backends' tolerances on a common
    scale (multipliers scale back by the same factor)."""
    scale = float(np.abs(problem.P.diagonal()).max()) or 1.0
    if scale == 1.0:
        return problem, 1.0
    return qpsolvers.Problem(problem.P / scale, problem.q / scale, problem.G, problem.h, problem.A, problem.b,
                             problem.lb, problem.ub), scale


class Solver:
    """A QP backend used step after step (it may keep state, e.g. proxsuite's warm-started QP object).

    Parameters
    ----------
    name : "analytic", "proxsuite", or a name in ``qpsolvers.available_solvers``
    fallback : optional backend name tried when this one fails (the switch is reported in the status)
    settings : mapping of backend settings, over the defaults of :data:`DEFAULT_SETTINGS`; each name is
        checked against what the backend accepts (a TypeError names an unknown one)

    Raises
    ------
    ValueError
        Unknown or uninstalled solver (the message lists the available ones).
    TypeError
        A setting the backend does not take.
    """

    def __init__(self, name: str = "analytic", fallback: str | None = None, settings=None):
        if name not in REGISTRY:
            raise ValueError(f"unknown or uninstalled solver {name!r}; available: {', '.join(available_solvers())}")
        self.name = name
        self.backend: Backend = REGISTRY[name]()
        settings = dict(settings or {})
        accepted = self.backend.accepts()
        unknown = sorted(set(settings) - accepted) if accepted is not None else []
        if unknown:
            known = ", ".join(sorted(accepted)) or "none"
            raise TypeError(f"solver {name!r} has no setting {', '.join(map(repr, unknown))}; it accepts: {known}")
        self.settings = {**self.backend.defaults, **settings}
        self.fallback = None if fallback is None else Solver(fallback)

    def solve(self, problem: qpsolvers.Problem) -> StepSolution:
        """Solve one ``qpsolvers.Problem``; raise :class:`SolverError` if no solution is found."""
        start = time.perf_counter()
        scaled, scale = scaled_cost(problem) if self.backend.scaled else (problem, 1.0)
        sol = self.backend.solve(scaled, self.settings)
        if scale != 1.0 and sol.z is not None:
            sol.z = sol.z * scale
        sol.solve_time = time.perf_counter() - start
        sol.solver = self.name
        u = sol.u
        if not sol.found or not np.isfinite(u).all():
            if self.fallback is not None:
                alt = self.fallback.solve(problem)
                alt.status = f"{self.name} failed ({sol.status}); fallback {alt.solver}: {alt.status}"
                return alt
            raise SolverError(f"solver {self.name!r} found no solution (status: {sol.status})")
        sol.active = OnRead(active_constraints, (problem, u))  # named when first read
        return sol


def solve(problem: qpsolvers.Problem, solver: str = "analytic", settings=None) -> StepSolution:
    """Solve one step problem with a named backend (a fresh :class:`Solver`; use a Solver to keep state)."""
    return Solver(solver, settings=settings).solve(problem)


__all__ = ["Backend", "StepSolution", "Solver", "SolverError", "InfeasibleStepError", "REGISTRY", "DEFAULT_SETTINGS",
           "available_solvers", "active_constraints", "solve"]

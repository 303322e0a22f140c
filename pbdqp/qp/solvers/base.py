"""The contract every QP backend follows: one signature, one result type."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import qpsolvers
import scipy.sparse as sp

from ...util.on_read import ComputedOnRead, OnRead


class Measured:
    """A residual of a :class:`StepSolution` measured on its kept ``qpsolvers.Solution``
    (``qp_solution``) at the first read (nan without one), or the value a backend gave."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:  # the dataclass's default: not given, measured when read
            return None
        value = obj.__dict__[self.name]
        if value is None:
            kept = obj.__dict__.get("qp_solution")
            value = obj.__dict__[self.name] = float("nan") if kept is None else float(getattr(kept, self.name)())
        return value

    def __set__(self, obj, value):
        obj.__dict__[self.name] = None if value is None else float(value)


@dataclass(eq=False)
class StepSolution:
    """What a backend returns for one step.

    Attributes
    ----------
    u : (n_u,) solution; status : str; found : bool; iterations : int (0 when not reported)
    solve_time : float, seconds (wall time of the backend call)
    active : list of str, names of the constraints with an active row (abs(G u − h) ≤ tol)
    z : (n_in,) inequality multipliers, when the backend gives them
    primal_residual, dual_residual, duality_gap : float (nan when not computed); a qpsolvers
        backend's are measured on its ``qpsolvers.Solution`` (``qp_solution``) when first read, not
        at every step (17 µs a step that a controller never reads)
    qp_solution : qpsolvers.Solution of a qpsolvers backend, or None
    (:class:`pbdqp.qp.Solver` sets ``active`` to an :class:`~pbdqp.util.on_read.OnRead`: the
    constraints are named from the step's problem when first read.)
    """

    u: np.ndarray
    status: str
    found: bool
    iterations: int = 0
    solve_time: float = 0.0
    active: list = ComputedOnRead(OnRead(list))
    z: np.ndarray | None = None
    primal_residual: float = Measured()
    dual_residual: float = Measured()
    duality_gap: float = Measured()
    solver: str = ""
    qp_solution: object = field(default=None, repr=False)


def active_constraints(problem, u, tol=1e-7) -> list[str]:
    """Names of the constraints (``problem.constraint_rows``) with a row active at u."""
    if problem.G is None:
        return []
    h = problem.h
    active = (h - problem.G @ u <= tol * (1 + np.abs(h))).tolist()
    return [name for name, start, stop in getattr(problem, "constraint_rows", [("G", 0, len(h))]) if any(active[start:stop])]


def dense_problem(problem):
    """``problem`` with P, G and A as dense arrays (a ``scipy.sparse`` matrix made dense): what a
    dense method (the active set, proxsuite's dense proxQP) works on; the problem itself when
    nothing is sparse."""
    if not any(sp.issparse(M) for M in (problem.P, problem.G, problem.A)):
        return problem
    full = [M.toarray() if sp.issparse(M) else M for M in (problem.P, problem.G, problem.A)]
    return qpsolvers.Problem(full[0], problem.q, full[1], problem.h, full[2], problem.b, problem.lb, problem.ub)


def inequality_rows(problem, equalities: bool = False):
    """(G, h) of a problem's inequalities with its bounds lb ≤ u ≤ ub as rows (and, when
    ``equalities``, A u = b as the two rows A u ≤ b, −A u ≤ −b); (None, None) when there are none."""
    n = len(problem.q)
    rows, rhs = ([problem.G], [problem.h]) if problem.G is not None else ([], [])
    if equalities and problem.A is not None:
        rows += [problem.A, -problem.A]
        rhs += [problem.b, -problem.b]
    if problem.ub is not None:
        rows.append(np.eye(n))
        rhs.append(problem.ub)
    if problem.lb is not None:
        rows.append(-np.eye(n))
        rhs.append(-problem.lb)
    if not rows:
        return None, None
    return np.vstack(rows), np.concatenate(rhs)


def not_found(n: int, status: str) -> StepSolution:
    """The result of a backend that found no solution."""
    return StepSolution(np.full(n, np.nan), status, False)


class Backend:
    """A QP backend: ``solve(problem, settings)`` for min ½uᵀPu + qᵀu s.t. Gu ≤ h, Au = b, lb ≤ u ≤ ub.

    A backend may keep state between calls of one :class:`~pbdqp.qp.solvers.Solver` (a warm start).
    It returns a :class:`StepSolution` (``found=False`` with a status when the problem has no
    solution) and raises only for programming errors. ``defaults`` are its settings; ``accepts``
    (a set of names, or None when the backend cannot tell) checks a user's settings.

    Attributes
    ----------
    name : str
    scaled : bool, whether :class:`Solver` divides the cost by its largest diagonal entry first
    """

    name = "backend"
    scaled = True
    defaults: dict = {}

    def accepts(self):
        """The setting names this backend takes, or None when it cannot tell."""
        return None

    def solve(self, problem, settings: dict) -> StepSolution:  # pragma: no cover - abstract
        raise NotImplementedError

"""The contract every QP backend follows: one signature, one result type."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import qpsolvers
import scipy.sparse as sp


@dataclass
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
    (``active`` is named from the step's problem when first read: :class:`pbdqp.qp.Solver` leaves
    the problem in ``pending``.)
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
    duality_gap: float = float("nan")
    solver: str = ""
    qp_solution: object = field(default=None, repr=False)
    pending: object = field(default=None, repr=False)

    def __getattribute__(self, name):
        if name == "active":
            pending = object.__getattribute__(self, "pending")
            if pending is not None:  # named on the first read
                object.__setattr__(self, "pending", None)
                object.__setattr__(self, "active", active_constraints(pending, object.__getattribute__(self, "u")))
        elif name in RESIDUALS:
            kept = object.__getattribute__(self, "qp_solution")
            if kept is not None:  # measured once, on the first read
                object.__setattr__(self, "qp_solution", None)
                for key in RESIDUALS:
                    object.__setattr__(self, key, float(getattr(kept, key)()))
        return object.__getattribute__(self, name)


#: the residuals :class:`StepSolution` measures when first read
RESIDUALS = ("primal_residual", "dual_residual", "duality_gap")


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

"""The paper's closed form as a backend: a Cholesky solve of P u = −q, no constraints (VI-C)."""

from __future__ import annotations

from ...errors import NotPositiveDefiniteError
from ..lagrange import cholesky_solve
from .base import Backend, StepSolution, not_found


class AnalyticBackend(Backend):
    """Solves an unconstrained step exactly; refuses any constraint with a clear error."""

    name = "analytic"
    scaled = False

    def accepts(self):
        return set()

    def solve(self, problem, settings: dict) -> StepSolution:
        if problem.G is not None or problem.A is not None or problem.lb is not None or problem.ub is not None:
            raise ValueError("the analytic solver handles no constraints (it is the paper's closed form); "
                             "use a QP solver such as 'proxsuite' or one of qpsolvers.available_solvers")
        try:
            u = cholesky_solve(problem.P, -problem.q)
        except NotPositiveDefiniteError:
            return not_found(len(problem.q), "P is not positive definite")
        return StepSolution(u, "solved", True, iterations=1)

"""proxsuite's dense proxQP used directly, its QP object kept and warm-started across steps."""

from __future__ import annotations

import numpy as np

from .base import Backend, StepSolution, dense_problem, inequality_rows


def _settings_names() -> set:
    import proxsuite

    s = proxsuite.proxqp.dense.QP(1, 0, 0).settings
    return {n for n in dir(s) if not n.startswith("_") and not callable(getattr(s, n))}


class ProxsuiteBackend(Backend):
    """proxsuite ``proxqp.dense.QP``: created once per problem size, then ``update`` + warm start."""

    name = "proxsuite"
    defaults = {"eps_abs": 1e-12, "eps_rel": 0.0}

    def __init__(self):
        self._qp = None
        self._dims = None

    def accepts(self):
        return _settings_names()

    def solve(self, problem, settings: dict) -> StepSolution:
        import proxsuite

        problem = dense_problem(problem)
        P, q, A, b = problem.P, problem.q, problem.A, problem.b
        n = len(q)
        G, h = inequality_rows(problem)  # bounds as rows of G u ≤ h
        n_eq = 0 if A is None else A.shape[0]
        n_in = 0 if G is None else G.shape[0]
        l = None if G is None else np.full(n_in, -1e20)
        dims = (n, n_eq, n_in)
        if self._qp is None or self._dims != dims:
            self._qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in)
            for key, value in settings.items():
                setattr(self._qp.settings, key, value)
            self._qp.settings.verbose = bool(settings.get("verbose", False))
            self._qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qp.init(P, q, A, b, G, l, h)
            self._dims = dims
        else:
            self._qp.update(H=P, g=q, A=A, b=b, C=G, l=l, u=h)
        self._qp.solve()
        solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        if self._qp.results.info.status != solved:
            # the previous step's solution can be a poor start when the active set changes: once
            # more from scratch before the step counts as failed
            self._qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
            self._qp.solve()
            self._qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        res = self._qp.results
        found = res.info.status == solved
        out = StepSolution(np.array(res.x), res.info.status.name, found, iterations=int(res.info.iter),
                           z=None if n_in == 0 else np.array(res.z))
        out.primal_residual = float(res.info.pri_res)
        out.dual_residual = float(res.info.dua_res)
        return out

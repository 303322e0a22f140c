"""A dense dual active-set QP solver (Goldfarb & Idnani 1983) compiled with numba, for the small
strictly convex problems of one controller step: min ½uᵀPu + qᵀu subject to G u ≤ h.

It starts from the unconstrained minimiser (the paper's analytic step, one Cholesky of P), then adds
the most violated constraint, moving primal and dual variables along the directions that keep the
active constraints tight and the multipliers of the others at zero, and drops a constraint whose
multiplier would turn negative; every iterate is dual feasible, so the first primal feasible one is
optimal. The reduced directions are recomputed from the Cholesky factor of P at each change of the
active set (n ≤ 20 here, so no factor updates are needed):

    Y = L⁻¹G_Aᵀ, S = YᵀY, d = L⁻¹G_pᵀ, r = S⁻¹Yᵀd (multiplier change), z = −L⁻ᵀ(d − Yr) (primal step).

:func:`solve` is called from the compiled rollouts for every step; :class:`ActiveSetBackend` makes it
a backend like the others (``solver="active_set"``), which is how it is checked against daqp and
proxsuite.
"""

from __future__ import annotations

import time

import numpy as np

from ...kinematics import compiled
from .base import Backend, StepSolution, dense_problem, inequality_rows, not_found

#: solve() return codes
SOLVED, INFEASIBLE, MAX_ITER, NOT_PD = 0, 1, 2, 3
STATUS = {SOLVED: "solved", INFEASIBLE: "infeasible", MAX_ITER: "iteration limit", NOT_PD: "P is not positive definite"}
#: a constraint counts as violated beyond TOL × (1 + |h_i|) (in the units of the scaled problem)
TOL = 1e-12

if compiled.available():
    from numba import njit

    @njit(**compiled.IN_PLACE)
    def cholesky_factor(A, L, n):
        """The Cholesky factor L (lower, L Lᵀ = A[:n, :n]) with the reciprocals of its pivots on the
        diagonal (L[a, a] holds 1 / L_aa: :func:`solve_lower` and :func:`solve_upper` multiply by
        them, no division on their critical path); False at a pivot that is not positive (NaN
        included)."""
        for a in range(n):
            s = A[a, a]
            for c in range(a):
                s -= L[a, c] * L[a, c]
            if not s > 0.0:
                return False
            inv = 1.0 / np.sqrt(s)  # one division per column, the column's entries multiplied by it
            L[a, a] = inv
            for r_ in range(a + 1, n):
                s = A[r_, a]
                for c in range(a):
                    s -= L[r_, c] * L[a, c]
                L[r_, a] = s * inv
        return True

    @njit(**compiled.IN_PLACE)
    def solve_lower(L, b, out, n):
        """out = L⁻¹ b (L from :func:`cholesky_factor`: its diagonal holds the pivots' reciprocals)."""
        for a in range(n):
            s = b[a]
            for c in range(a):
                s -= L[a, c] * out[c]
            out[a] = s * L[a, a]

    @njit(**compiled.IN_PLACE)
    def solve_upper(L, b, out, n):
        """out = L⁻ᵀ b (L from :func:`cholesky_factor`)."""
        for a in range(n - 1, -1, -1):
            s = b[a]
            for c in range(a + 1, n):
                s -= L[c, a] * out[c]
            out[a] = s * L[a, a]

    @njit(**compiled.IN_PLACE)
    def scaled_violation(excess, bound):
        """A row's violation as the solver judges it: its excess g·x − h over 1 + |h| (a row is
        violated where this exceeds ``tol``, :data:`TOL`)."""
        return excess / (1.0 + abs(bound))

    @njit(**compiled.IN_PLACE)
    def solve(P, q, G, h, x, lam, active, L, Y, S, Ls, d, r, w, tmp, idx, tol, max_iter, factored=False):
        """Solve min ½xᵀPx + qᵀx s.t. G x ≤ h into x (n,), multipliers lam (m,) and active (m,) flags.

        Work arrays: L, Y, S, Ls (n, n); d, r, w, tmp (n,); idx (n,) int. Returns (status, iterations)
        with status SOLVED, INFEASIBLE, MAX_ITER or NOT_PD. ``factored``: L already holds P's
        Cholesky factor and x the unconstrained minimiser −P⁻¹q (the caller solved that step), the
        start this solver would compute (the same numbers).
        """
        n, m = q.shape[0], h.shape[0]
        for i in range(m):
            lam[i] = 0.0
            active[i] = False
        if not factored:
            if not cholesky_factor(P, L, n):
                return NOT_PD, 0
            solve_lower(L, q, tmp, n)
            solve_upper(L, tmp, x, n)
            for a in range(n):
                x[a] = -x[a]
        k, it = 0, 0
        while True:
            p, worst = -1, 0.0
            for i in range(m):
                if active[i]:
                    continue
                v = -h[i]
                for a in range(n):
                    v += G[i, a] * x[a]
                v = scaled_violation(v, h[i])
                if v > tol and v > worst:
                    worst, p = v, i
            if p < 0:
                return SOLVED, it
            lam_p = 0.0
            changed = True
            while True:
                it += 1
                if it > max_iter:
                    return MAX_ITER, it
                if changed:  # Y = L⁻¹ G_Aᵀ and the Cholesky factor of S = YᵀY
                    for j in range(k):
                        solve_lower(L, G[idx[j]], tmp, n)
                        for a in range(n):
                            Y[a, j] = tmp[a]
                    for i in range(k):
                        for j in range(i + 1):
                            s = 0.0
                            for a in range(n):
                                s += Y[a, i] * Y[a, j]
                            S[i, j] = s
                            S[j, i] = s
                    if k > 0 and not cholesky_factor(S, Ls, k):
                        return NOT_PD, it
                    changed = False
                solve_lower(L, G[p], d, n)
                for j in range(k):  # r = S⁻¹ Yᵀ d
                    s = 0.0
                    for a in range(n):
                        s += Y[a, j] * d[a]
                    tmp[j] = s
                if k > 0:
                    solve_lower(Ls, tmp, w, k)
                    solve_upper(Ls, w, r, k)
                dd, zz = 0.0, 0.0
                for a in range(n):  # w = d − Y r
                    s = d[a]
                    for j in range(k):
                        s -= Y[a, j] * r[j]
                    w[a] = s
                    zz += s * s
                    dd += d[a] * d[a]
                v = -h[p]
                for a in range(n):
                    v += G[p, a] * x[a]
                t2 = v / zz if zz > 1e-14 * dd else np.inf
                t1, l = np.inf, -1
                for j in range(k):
                    if r[j] > 1e-14:
                        ratio = lam[idx[j]] / r[j]
                        if ratio < t1:
                            t1, l = ratio, j
                if t1 == np.inf and t2 == np.inf:
                    return INFEASIBLE, it
                t = t1 if t1 < t2 else t2
                for j in range(k):
                    lam[idx[j]] -= t * r[j]
                lam_p += t
                if t2 < np.inf:
                    solve_upper(L, w, tmp, n)  # z = −L⁻ᵀ w
                    for a in range(n):
                        x[a] -= t * tmp[a]
                if t2 <= t1:  # full step: p joins the active set
                    idx[k] = p
                    k += 1
                    active[p] = True
                    lam[p] = lam_p
                    break
                drop = idx[l]  # partial step: l leaves the active set
                active[drop] = False
                lam[drop] = 0.0
                for j in range(l, k - 1):
                    idx[j] = idx[j + 1]
                k -= 1
                changed = True


def workspace(n: int) -> tuple:
    """The work arrays of :func:`solve` for n unknowns."""
    return (np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty(n), np.empty(n),
            np.empty(n), np.empty(n), np.empty(n, dtype=np.int64))


class ActiveSetBackend(Backend):
    """The compiled dual active-set solver as a backend (inequalities G u ≤ h; equalities and
    bounds are given to it as pairs of rows)."""

    name = "active_set"
    defaults = {"tol": TOL, "max_iter": 1000}

    def accepts(self):
        return {"tol", "max_iter"}

    def solve(self, problem, settings: dict) -> StepSolution:
        problem = dense_problem(problem)
        P, q = np.ascontiguousarray(problem.P, float), np.ascontiguousarray(problem.q, float)
        n = len(q)
        G, h = inequality_rows(problem, equalities=True)
        G = np.zeros((0, n)) if G is None else np.ascontiguousarray(G, float)
        h = np.zeros(0) if h is None else np.ascontiguousarray(h, float)
        x, lam, active = np.empty(n), np.empty(len(h)), np.empty(len(h), dtype=np.bool_)
        start = time.perf_counter()
        status, iterations = solve(P, q, G, h, x, lam, active, *workspace(n), float(settings["tol"]), int(settings["max_iter"]))
        elapsed = time.perf_counter() - start
        if status != SOLVED:
            out = not_found(n, STATUS[status])
            out.iterations = iterations
            return out
        m_in = 0 if problem.G is None else problem.G.shape[0]
        return StepSolution(x, "solved", True, iterations=iterations, solve_time=elapsed,
                            z=lam[:m_in].copy() if m_in else None)

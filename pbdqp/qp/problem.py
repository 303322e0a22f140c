"""The step problem: tasks and constraints stacked into one QP in the step unknown u (the formulation of docs/concepts.md)."""

from __future__ import annotations

import numpy as np
import qpsolvers

from .constraints import Constraint
from .tasks import imitation_tasks


def stack_constraints(constraints, state, kind: str, owners: list | None = None):
    """Stack the rows of ``constraints`` at ``state``: (G, h, rows) for ``kind="inequalities"``
    (G u ≤ h) or (A, b, rows) for ``"equalities"`` (A u = b); rows lists (name, start, stop) of each
    constraint's rows; (None, None, []) when no constraint gives any. ``owners``, a list, gets the
    constraint of each entry of rows appended (names may repeat: two constraints of one kind)."""
    blocks, rhs, rows = [], [], []
    start = 0
    for con in constraints:
        out = getattr(con, kind)(state)
        if out is None:
            continue
        G, h = out
        if type(G) is not np.ndarray or G.ndim != 2 or G.dtype != np.float64:  # the library's rows are already so
            G = np.atleast_2d(np.asarray(G, dtype=float))
        if type(h) is not np.ndarray or h.ndim != 1 or h.dtype != np.float64:
            h = np.atleast_1d(np.asarray(h, dtype=float))
        blocks.append(G)
        rhs.append(h)
        rows.append((con.name, start, start + len(h)))
        if owners is not None:
            owners.append(con)
        start += len(h)
    if not blocks:
        return None, None, []
    return np.concatenate(blocks), np.concatenate(rhs), rows


class StepProblem:
    """min_u Σ_tasks (M u − c)ᵀ W (M u − c) subject to every constraint's G u ≤ h and A u = b.

    As a QP: ½ uᵀ P u + qᵀ u with P = 2 Σ MᵀWM and q = −2 Σ MᵀWc.

    Parameters
    ----------
    tasks : sequence of Task (default: the three tasks of eq. 13)
    constraints : sequence of Constraint
    damping : float ≥ 0, a Tikhonov term damping · ‖S u‖² added to the tasks' (pink's ``damping``,
        ½ damping ‖Δθ‖² in its ½-scaled cost; default 0)
    """

    def __init__(self, tasks=None, constraints=(), damping: float = 0.0):
        self.tasks = list(imitation_tasks() if tasks is None else tasks)
        self.constraints = list(constraints)
        self.damping = float(damping)
        if not self.tasks:
            raise ValueError("a step problem needs at least one task")
        if not self.damping >= 0:
            raise ValueError(f"damping must be ≥ 0, got {damping}")

    def tikhonov(self, P, state) -> None:
        """Add 2 · damping · SᵀS to the step's P (n_u, n_u) in place (the damping's part of 2 Σ MᵀWM)."""
        if self.damping > 0:
            if state.space.identity:
                P.flat[::P.shape[0] + 1] += 2.0 * self.damping
            else:
                P += 2.0 * self.damping * (state.S.T @ state.S)

    def residuals(self, state, check_finite: bool = True):
        """[(M, c, W)] of every task, each checked: M (k, n_u), c (k,), W (k, k), finite (a ValueError
        names the task, the expected and the given shapes; ``check_finite=False`` leaves the values
        to the caller: :meth:`cost` checks its P and q, which hold every NaN and infinity of them)."""
        out = []
        for task in self.tasks:
            if getattr(task, "well_formed", False):  # the library's kinds: shapes and finiteness by construction
                out.append(task.residual(state))
                continue
            M, c, W = (v if type(v) is np.ndarray and v.dtype == np.float64 else np.asarray(v, float) for v in task.residual(state))
            k = M.shape[0] if M.ndim == 2 else -1
            if M.ndim != 2 or M.shape[1] != state.n_u or c.shape != (k,) or W.shape != (k, k):
                name = getattr(task, "name", type(task).__name__)
                raise ValueError(f"task {name!r} ({type(task).__name__}): residual(state) must return M (k, {state.n_u}) "
                                 f"for the step's {state.n_u} unknowns, c (k,) and W (k, k); got M {M.shape}, c {c.shape}, "
                                 f"W {W.shape}")
            if check_finite and not (np.isfinite(M).all() and np.isfinite(c).all() and np.isfinite(W).all()):
                name = getattr(task, "name", type(task).__name__)
                raise ValueError(f"task {name!r} ({type(task).__name__}): its residual holds NaN or infinite values")
            out.append((M, c, W))
        return out

    def weight_note(self, state) -> str | None:
        """Why the step's P may not be positive definite: the tasks whose weight W is not symmetric
        positive semidefinite at ``state`` (a negative weight rewards the residual instead of
        penalising it), named with W's smallest eigenvalue; None when every W is."""
        bad = []
        for task, (_, _, W) in zip(self.tasks, self.residuals(state)):
            if not W.size:
                continue
            scale = max(float(np.abs(W).max()), 1e-300)
            low = float(np.linalg.eigvalsh(0.5 * (W + W.T)).min())
            if not np.allclose(W, W.T, rtol=1e-9, atol=1e-12 * scale) or low < -1e-12 * scale:
                bad.append(f"task {getattr(task, 'name', type(task).__name__)!r} ({type(task).__name__}): its weight W is not "
                           f"symmetric positive semidefinite (smallest eigenvalue of its symmetric part {low:.3g})")
        return "; ".join(bad) or None

    def cost(self, state):
        """(P, q) of ½ uᵀPu + qᵀu; a ValueError names the task whose residual is not finite."""
        P = q = None
        for M, c, W in self.residuals(state, check_finite=False):
            MW = M.T @ W
            if P is None:  # the first task's terms themselves: 0 + x and 0 − y to the bit, without the zeros
                P, q = MW @ M, -(MW @ c)
            else:
                P += MW @ M
                q -= MW @ c
        P = P + P.T  # 2 P symmetrised: 2.0 * (P + P.T) / 2.0 to the bit
        self.tikhonov(P, state)
        if not (np.isfinite(P).all() and np.isfinite(q).all()):  # a NaN or an infinity of any M, c, W is here
            self.residuals(state)  # names the task
            raise ValueError("the step's cost is not finite: the tasks' terms overflow (weights too large?)")
        return P, 2.0 * q

    def inequalities(self, state, owners: list | None = None):
        """(G, h, rows): stacked G u ≤ h and which rows belong to which constraint (name, start, stop);
        ``owners`` gets each entry's constraint (:func:`stack_constraints`)."""
        return stack_constraints(self.constraints, state, "inequalities", owners)

    def equalities(self, state):
        """(A, b, rows): stacked A u = b ((None, None, []) at once when no constraint has any)."""
        if all(type(c).equalities is Constraint.equalities for c in self.constraints):
            return None, None, []
        return stack_constraints(self.constraints, state, "equalities")

    def qp(self, state, explicit: bool = False) -> qpsolvers.Problem:
        """The step as a ``qpsolvers.Problem``.

        With ``explicit=True`` the task velocities are kept as unknowns with equality constraints
        (the Lagrangian form of VI-C): the first task's residual stays in u (ξ̇^θ in the paper), and
        every further task i gets its own unknown v_i with v_i = M_i u (ξ̇^x = J ξ̇^θ and
        ξ̇^y = A^z ξ̇^x for the tasks of eq. 13): z = (u, v_2, …, v_m). The first ``state.n_u``
        entries of its solution are u.

        The returned problem carries ``constraint_rows``: a list of (name, start, stop) of its G rows,
        and ``constraint_owners``: the constraint of each.
        """
        owners = []
        G, h, rows = self.inequalities(state, owners)
        A, b, eq_rows = self.equalities(state)
        if not explicit:
            P, q = self.cost(state)
            problem = qpsolvers.Problem(P, q, G, h, A, b)
        else:
            res = self.residuals(state)
            n = state.n_u
            first, rest = res[0], res[1:]
            sizes = [len(c) for _, c, _ in rest]
            N = n + sum(sizes)
            P = np.zeros((N, N))
            q = np.zeros(N)
            M0, c0, W0 = first
            P[:n, :n] = 2.0 * M0.T @ W0 @ M0
            self.tikhonov(P[:n, :n], state)
            q[:n] = -2.0 * M0.T @ W0 @ c0
            A_rows, b_rows = [], []
            off = n
            for (M, c, W), m in zip(rest, sizes):
                P[off:off + m, off:off + m] = 2.0 * W
                q[off:off + m] = -2.0 * W @ c
                row = np.zeros((m, N))
                row[:, :n] = M
                row[:, off:off + m] = -np.eye(m)
                A_rows.append(row)
                b_rows.append(np.zeros(m))
                off += m
            if A is not None:
                A_rows.append(np.hstack([A, np.zeros((A.shape[0], N - n))]))
                b_rows.append(b)
            if G is not None:
                G = np.hstack([G, np.zeros((G.shape[0], N - n))])
            A_all = np.vstack(A_rows) if A_rows else None
            b_all = np.concatenate(b_rows) if b_rows else None
            problem = qpsolvers.Problem(P, q, G, h, A_all, b_all)
        problem.constraint_rows, problem.constraint_owners = rows, owners
        problem.equality_rows = eq_rows
        return problem

"""Slack mode: a step problem whose inequalities may be violated at an exact penalty."""

from __future__ import annotations

import numpy as np
import qpsolvers


def with_slack(qp: qpsolvers.Problem, weight: float) -> qpsolvers.Problem:
    """The problem with one slack s_i ≥ 0 per inequality row: G u − s ≤ h, unknowns (u, s).

    The slacks cost c·(weight·Σ s_i + ½ Σ s_i²) with c the largest diagonal entry of P: an exact
    (linear) penalty, so a feasible step keeps s = 0 whenever ``weight`` exceeds its multipliers
    (relative to c), plus a small quadratic term that keeps the problem strictly convex.
    """
    if not weight > 0:
        raise ValueError(f"the slack weight must be > 0, got {weight}")
    n, m = len(qp.q), qp.G.shape[0]
    c = float(np.abs(qp.P.diagonal()).max()) or 1.0
    P = np.zeros((n + m, n + m))
    P[:n, :n] = qp.P
    P[n:, n:] = c * np.eye(m)
    G = np.block([[qp.G, -np.eye(m)], [np.zeros((m, n)), -np.eye(m)]])
    h = np.concatenate([qp.h, np.zeros(m)])
    A = None if qp.A is None else np.hstack([qp.A, np.zeros((qp.A.shape[0], m))])
    out = qpsolvers.Problem(P, np.concatenate([qp.q, np.full(m, c * weight)]), G, h, A, qp.b)
    out.constraint_rows = getattr(qp, "constraint_rows", [])
    out.equality_rows = getattr(qp, "equality_rows", [])
    return out

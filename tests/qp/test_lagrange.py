"""The controller (paper VI-C): analytic Lagrange solution vs every QP backend, constraints, KKT."""

import numpy as np
import pytest
import qpsolvers
from steps import FakeState, step_problem

from pbdqp.qp import NotPositiveDefiniteError, cholesky_solve
from pbdqp.qp import lagrange_step, solve

QP_BACKENDS = ["proxsuite"] + sorted(qpsolvers.available_solvers)


def test_lagrange_closed_form_is_the_stationary_point(random_steps):
    for J, Az, c, W in random_steps[:200]:
        u = lagrange_step(J, Az, c[0], c[1], c[2], *W)
        # ∇H = 0 (eqs. 14–17): W^θ(u − c1) + JᵀW^x(Ju − c2) + (AzJ)ᵀW^y(AzJu − c4) = 0
        g = W[0] @ (u - c[0]) + J.T @ W[1] @ (J @ u - c[1]) + (Az @ J).T @ W[2] @ (Az @ J @ u - c[2])
        assert np.linalg.norm(g) <= 1e-9 * (1 + np.linalg.norm(W[0] @ c[0]) + np.linalg.norm(J.T @ W[1] @ c[1]))
        # and the stacked least-squares problem gives the same u (independent solve)
        L = [np.linalg.cholesky(w).T for w in W]
        A = np.vstack([L[0], L[1] @ J, L[2] @ Az @ J])
        b = np.concatenate([L[0] @ c[0], L[1] @ c[1], L[2] @ c[2]])
        np.testing.assert_allclose(u, np.linalg.lstsq(A, b, rcond=None)[0], rtol=1e-8, atol=1e-12)


def test_explicit_lagrangian_form_equals_reduced_form(random_steps):
    state = FakeState(4)
    for J, Az, c, W in random_steps[:300]:
        problem = step_problem(J, Az, c, W)
        u = solve(problem.qp(state), "analytic").u
        explicit = problem.qp(state, explicit=True)
        # solve the KKT system of the equality-constrained form directly
        m = explicit.A.shape[0]
        K = np.block([[explicit.P, explicit.A.T], [explicit.A, np.zeros((m, m))]])
        z = np.linalg.solve(K, np.concatenate([-explicit.q, explicit.b]))
        np.testing.assert_allclose(z[:4], u, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(u, lagrange_step(J, Az, c[0], c[1], c[2], *W), rtol=1e-9, atol=1e-13)


def test_lagrange_step_shape_errors():
    J, Az = np.ones((3, 2)), np.ones((4, 3))
    W = lambda d: np.eye(d)  # noqa: E731
    with pytest.raises(ValueError, match="c2 must have shape"):
        lagrange_step(J, Az, np.zeros(2), np.zeros(2), np.zeros(4), W(2), W(3), W(4))
    with pytest.raises(ValueError, match="Az"):
        lagrange_step(J, np.ones((4, 2)), np.zeros(2), np.zeros(3), np.zeros(4), W(2), W(3), W(4))
    with pytest.raises(ValueError, match="not positive definite"):
        lagrange_step(J, Az, np.zeros(2), np.zeros(3), np.zeros(4), -W(2), W(3) * 0, W(4) * 0)


def test_cholesky_solve_batched_and_single(rng):
    A = rng.normal(size=(50, 6, 6))
    P = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(6)
    b = rng.normal(size=(50, 6))
    np.testing.assert_allclose(cholesky_solve(P, b), np.linalg.solve(P, b[:, :, None])[:, :, 0], rtol=1e-10)
    with pytest.raises(NotPositiveDefiniteError, match="batch entry"):
        cholesky_solve(-P, b)
    np.testing.assert_allclose(cholesky_solve(P[0], b[0]), np.linalg.solve(P[0], b[0]), rtol=1e-10)
    with pytest.raises(NotPositiveDefiniteError):
        cholesky_solve(-P[0], b[0])

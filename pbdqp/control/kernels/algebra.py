"""The compiled step's linear algebra (numba): the metric's quadratic forms, latent projections,
products without temporaries, the step's normal equations of :func:`pbdqp.qp.lagrange.normal_equations`
(:func:`step_normal_equations`, tested equal to it) and a Cholesky solve that reports a
non-positive pivot instead of taking its square root."""

from __future__ import annotations

from ...kinematics import compiled

if compiled.available():
    from numba import njit

    from ...qp.solvers.active_set import cholesky_factor, solve_lower, solve_upper

    @njit(cache=True, error_model="numpy")
    def quad_diff(v, ref, W):
        """(v − ref)ᵀ W (v − ref) without temporaries (one term of eq. 12)."""
        s = 0.0
        for a in range(v.shape[0]):
            t = 0.0
            for b in range(v.shape[0]):
                t += W[a, b] * (v[b] - ref[b])
            s += (v[a] - ref[a]) * t
        return s

    @njit(cache=True, error_model="numpy")
    def project(v, mean, A, out):
        for a in range(A.shape[1]):
            s = 0.0
            for i in range(A.shape[0]):
                s += A[i, a] * (v[i] - mean[i])
            out[a] = s

    @njit(cache=True, error_model="numpy")
    def matmul(A, B, out, transpose_a):
        """out = A B, or Aᵀ B when ``transpose_a``, without temporaries."""
        rows, inner = (A.shape[1], A.shape[0]) if transpose_a else (A.shape[0], A.shape[1])
        for i in range(rows):
            for k in range(B.shape[1]):
                s = 0.0
                for m in range(inner):
                    s += (A[m, i] if transpose_a else A[i, m]) * B[m, k]
                out[i, k] = s

    @njit(cache=True, error_model="numpy")
    def two_products(A, x, transpose_a, B, y, transpose_b, out):
        """out = op(A) x + op(B) y, op = transpose or not."""
        for i in range(out.shape[0]):
            s = 0.0
            for m in range(x.shape[0]):
                s += (A[m, i] if transpose_a else A[i, m]) * x[m]
            for m in range(y.shape[0]):
                s += (B[m, i] if transpose_b else B[i, m]) * y[m]
            out[i] = s

    @njit(cache=True, error_model="numpy")
    def step_normal_equations(P_const, WM_theta, W_x, W_hand, AzW_y, Mx, c1, c2, c4, g, WMx, P, q):
        """P, q (written in place) of :func:`pbdqp.qp.lagrange.normal_equations` for one step;
        g (D_x,) and WMx (D_x, n_u) are work arrays."""
        Dx, nu = c2.shape[0], Mx.shape[1]
        two_products(W_x, c2, True, AzW_y, c4, False, g)  # g = W^x c2 + A^zᵀW^y c4 (W^x symmetric)
        two_products(WM_theta, c1, True, Mx, g, True, q)  # q = M_θᵀW^θc1 + Mxᵀ g
        matmul(W_hand, Mx, WMx, False)
        for a in range(nu):
            for bb in range(a, nu):
                s = P_const[a, bb]
                for d in range(Dx):
                    s += Mx[d, a] * WMx[d, bb]
                P[a, bb] = s
                P[bb, a] = s

    @njit(cache=True, error_model="numpy")
    def cholesky_solve(P, q, L, z, u):
        """Solve P u = q by Cholesky into u; False (u untouched) when a pivot is not positive."""
        n = q.shape[0]
        if not cholesky_factor(P, L, n):
            return False
        solve_lower(L, q, z, n)
        solve_upper(L, z, u, n)
        return True

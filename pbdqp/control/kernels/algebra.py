"""The compiled step's linear algebra (numba): the metric's quadratic forms, latent projections,
products without temporaries, the step's normal equations of :func:`pbdqp.qp.lagrange.normal_equations`
(:func:`step_normal_equations`, tested equal to it) and a Cholesky solve that reports a
non-positive pivot instead of taking its square root."""

from __future__ import annotations

from ...kinematics import compiled

if compiled.available():
    from numba import njit

    from ...qp.solvers.active_set import cholesky_factor, solve_lower, solve_upper

    @njit(**compiled.IN_PLACE)
    def quad_diff(v, ref, W):
        """(v − ref)ᵀ W (v − ref) without temporaries (one term of eq. 12)."""
        s = 0.0
        for a in range(v.shape[0]):
            t = 0.0
            for b in range(v.shape[0]):
                t += W[a, b] * (v[b] - ref[b])
            s += (v[a] - ref[a]) * t
        return s

    @njit(**compiled.IN_PLACE)
    def project(v, mean, A, out):
        """out = Aᵀ (v − mean), the latent coordinates ξ of eq. 2 (X − X̄ = A ξ): A's rows scaled by the
        difference and added, each entry summed over i in order (v − mean taken once per i)."""
        for a in range(A.shape[1]):
            out[a] = 0.0
        for i in range(A.shape[0]):
            d = v[i] - mean[i]
            for a in range(A.shape[1]):
                out[a] += A[i, a] * d

    @njit(**compiled.IN_PLACE)
    def matmul(A, B, out, transpose_a):
        """out = A B, or Aᵀ B when ``transpose_a``, without temporaries. Written as rows of B scaled
        and added (out[i] += A[i, m] B[m]): the innermost loop runs over independent entries, which
        the processor pipelines, where a dot product per entry waits on its own sum. Each entry is
        summed over m in the same order either way. The two cases are two loop nests: choosing the
        entry of A by ``transpose_a`` inside the loop over m cost 15 % of a step's two products
        (383 against 326 ns), and one nest reading A through its flat view with the case's two
        strides was 5–10 % slower than the two."""
        if transpose_a:
            for i in range(A.shape[1]):
                for k in range(B.shape[1]):
                    out[i, k] = 0.0
                for m in range(A.shape[0]):
                    a = A[m, i]
                    for k in range(B.shape[1]):
                        out[i, k] += a * B[m, k]
        else:
            for i in range(A.shape[0]):
                for k in range(B.shape[1]):
                    out[i, k] = 0.0
                for m in range(A.shape[1]):
                    a = A[i, m]
                    for k in range(B.shape[1]):
                        out[i, k] += a * B[m, k]

    @njit(**compiled.IN_PLACE)
    def add_product(M, v, transposed, out):
        """out += op(M) v, op = transpose or not, each entry summed in the order of v (a transposed M
        as its rows scaled and added, a plain one as dot products: both read M along its rows)."""
        if transposed:
            for m in range(v.shape[0]):
                for i in range(out.shape[0]):
                    out[i] += M[m, i] * v[m]
        else:
            for i in range(out.shape[0]):
                s = out[i]
                for m in range(v.shape[0]):
                    s += M[i, m] * v[m]
                out[i] = s

    @njit(**compiled.IN_PLACE)
    def two_products(A, x, transpose_a, B, y, transpose_b, out):
        """out = op(A) x + op(B) y, op = transpose or not."""
        for i in range(out.shape[0]):
            out[i] = 0.0
        add_product(A, x, transpose_a, out)
        add_product(B, y, transpose_b, out)

    @njit(**compiled.IN_PLACE)
    def step_normal_equations(P_const, WM_theta, W_x, AzW_y, A_x, RA, JS, c1, c2, c4, g, Ag, K, P, q):
        """P, q (written in place) of :func:`pbdqp.qp.lagrange.normal_equations` for one step, its
        hand term as Kᵀ K with K = RA J̃S (RA (r, n_x): :func:`pbdqp.qp.lagrange.hand_factor` of
        W_hand, r = D_x; or two such factors stacked, r = 2 D_x, for targets between two steps) and
        b's as J̃Sᵀ (A^x g): Mₓ = A^xᵀ J̃S is never formed. g (D_x,), Ag (n_x,) and K (≥ r, n_u) are
        work arrays."""
        r, nu = RA.shape[0], JS.shape[1]
        matmul(RA, JS, K, False)  # K = R A^xᵀ J̃ S (its first r rows)
        two_products(W_x, c2, True, AzW_y, c4, False, g)  # g = W^x c2 + A^zᵀW^y c4 (W^x symmetric)
        for i in range(Ag.shape[0]):
            Ag[i] = 0.0
        add_product(A_x, g, False, Ag)  # A^x g
        two_products(WM_theta, c1, True, JS, Ag, True, q)  # q = M_θᵀW^θc1 + (J̃S)ᵀ A^x g = M_θᵀW^θc1 + Mₓᵀ g
        for a in range(nu):  # P = P_const + Kᵀ K: its upper triangle, mirrored (each sum in a register)
            for bb in range(a, nu):
                s = P_const[a, bb]
                for d in range(r):
                    s += K[d, a] * K[d, bb]
                P[a, bb] = s
                P[bb, a] = s

    @njit(**compiled.IN_PLACE)
    def cholesky_solve(P, q, L, z, u):
        """Solve P u = q by Cholesky into u; False (u untouched) when a pivot is not positive."""
        n = q.shape[0]
        if not cholesky_factor(P, L, n):
            return False
        solve_lower(L, q, z, n)
        solve_upper(L, z, u, n)
        return True

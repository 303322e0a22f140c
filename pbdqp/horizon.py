"""Whole-horizon optimisation of the imitation metric (beyond the paper's greedy step), with casadi.

The greedy controller of VI-C minimises each step's H given where the previous step left the robot.
Here all T − 1 postures are optimised at once for the total Σ_j H_j (eq. 12 at every step, with the
exact forward kinematics), subject to joint-position and velocity limits and hand half-spaces at
every step:

- ``method="qp"``: sequential QP. The kinematics are linearised around the current trajectory
  (starting from the greedy rollout), which makes the total H a quadratic whose Hessian is block
  diagonal (H_j depends on θ_j alone) plus the banded coupling of the velocity terms; one sparse QP
  over all steps is solved by casadi's ``conic`` (osqp by default, hpipm or qpOASES on request), the
  step is accepted by a backtracking line search on the exact objective, and this is repeated.
- ``method="nlp"``: the exact problem, the forward kinematics as a casadi expression graph built from
  the model's joint placements and axes (:func:`casadi_kinematics`; the ``pin`` wheel has no
  pinocchio.casadi), solved by ipopt from the greedy rollout.

The decision variables are the latent joint coordinates ξ^θ_j (``space="latent"``) or all joint
angles θ_j (``space="joint"``, with the same damping of never-demonstrated directions as the greedy
controller, on θ_j − θ_{j−1}).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .metric import MAX_PRECISION, imitation_cost, step_costs, targets
from .qp.constraints import HalfSpace, JointLimits, VelocityLimits
from .reproduction import Reproduction, object_vector, reproduce

METHODS = ("qp", "nlp")


def casadi_kinematics(robot) -> ca.Function:
    """A casadi Function θ (n_joints,) → (x (3 n_hands,), J (3 n_hands, n_joints)) of the robot's hands.

    Built from the same joint placements and axes as :class:`pbdqp.chain.KinematicChain`.
    """
    chain = robot.chain
    theta = ca.SX.sym("theta", robot.n_joints)
    Rs, ps = [], []
    for js in chain.joints:
        q = theta[js.column] if js.column >= 0 else js.fixed_value
        if js.parent >= 0:
            Rp, pp = Rs[js.parent], ps[js.parent]
        else:
            Rp, pp = ca.SX.eye(3), ca.SX.zeros(3)
        p = pp + ca.mtimes(Rp, ca.DM(js.translation))
        R = ca.mtimes(Rp, ca.DM(js.rotation))
        a = ca.DM(js.axis)
        if js.revolute:
            K = ca.DM([[0, -js.axis[2], js.axis[1]], [js.axis[2], 0, -js.axis[0]], [-js.axis[1], js.axis[0], 0]])
            R = ca.mtimes(R, ca.SX.eye(3) + ca.sin(q) * K + (1 - ca.cos(q)) * ca.mtimes(K, K))
        else:
            p = p + ca.mtimes(R, a) * q
        Rs.append(R)
        ps.append(p)
    xs = [ps[j] + ca.mtimes(Rs[j], ca.DM(pf)) for j, pf, _, _ in chain.hands]
    x = ca.vertcat(*xs)
    return ca.Function("hands", [theta], [x, ca.jacobian(x, theta)], ["theta"], ["x", "J"])


def _bounds(constraints, robot, dt):
    lower, upper, vmax, planes = None, None, None, []
    for c in constraints:
        if isinstance(c, JointLimits):
            lo, hi = c.bounds(robot)
            lower = lo if lower is None else np.maximum(lower, lo)
            upper = hi if upper is None else np.minimum(upper, hi)
        elif isinstance(c, VelocityLimits):
            v = np.broadcast_to(c.max_velocity * dt, (robot.n_joints,))
            vmax = v if vmax is None else np.minimum(vmax, v)
        elif isinstance(c, HalfSpace):
            planes.append((c._index(robot), c.normal, c.offset))
        else:
            raise ValueError(f"optimize_trajectory handles JointLimits, VelocityLimits and HalfSpace constraints, not {c.name}")
    return lower, upper, vmax, planes


class _Horizon:
    """Objective pieces of the whole trajectory, in the decision variables z = (u_1 … u_{T−1})."""

    def __init__(self, skill, robot, o, space, damping, theta0, max_precision):
        self.tg = tg = targets(skill, max_precision)
        self.robot, self.o, self.space, self.T = robot, o, space, skill.T
        A = tg.A["theta"]
        self.S = A if space == "latent" else np.eye(robot.n_joints)
        self.offset = tg.mean["theta"] if space == "latent" else np.zeros(robot.n_joints)
        self.nu = self.S.shape[1]
        self.theta0 = theta0
        self.N = (np.eye(robot.n_joints) - A @ A.T) if space == "joint" and damping > 0 else None
        self.damping = damping

    def theta(self, z):
        """Postures θ_1..θ_{T−1} (T − 1, n_joints) of the decision vector z."""
        return z.reshape(self.T - 1, self.nu) @ self.S.T + self.offset

    def z_of(self, theta):
        """The decision vector of postures θ (T, n_joints) (θ_0 is fixed and left out)."""
        if self.space == "latent":
            return ((theta[1:] - self.offset) @ self.S).ravel()
        return theta[1:].ravel().copy()

    def objective(self, z):
        """(total H over steps 1..T−1, damping term) with the exact kinematics."""
        th = np.vstack([self.theta0, self.theta(z)])
        x = self.robot.hands(th)
        H = step_costs(self.tg, th, x, x - self.o)
        damp = 0.0
        if self.N is not None:
            d = np.diff(th, axis=0) @ self.N.T
            damp = self.damping * float((d ** 2).sum())
        return float(H[1:].sum()), damp


def optimize_trajectory(skill, robot, object_position, constraints=(), method: str = "qp", space: str = "latent",
                        theta0=None, damping: float = 1e4, iterations: int = 30, qp_solver: str = "osqp",
                        max_precision: float = MAX_PRECISION, tol: float = 1e-9, verbose: bool = False) -> Reproduction:
    """Optimise all T − 1 steps at once for the total imitation metric (see module docstring).

    Parameters
    ----------
    skill, robot, object_position, space, theta0, damping : as :func:`pbdqp.reproduce`
    constraints : JointLimits, VelocityLimits and HalfSpace, enforced at every step
    method : "qp" (sequential sparse QP through casadi's conic) or "nlp" (ipopt, exact kinematics)
    iterations : sequential-QP iterations (re-linearisations) for ``method="qp"``
    qp_solver : casadi conic plugin for ``method="qp"`` ("osqp", "hpipm", "qpoases", ...)

    Returns
    -------
    Reproduction whose ``stats`` hold the greedy start's total H ("H_greedy"), the final total
    ("H_total"), the objective history and the solver's status.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    constraints = list(constraints)
    o = object_vector(object_position, robot.n_hands)
    dt = float(skill.t[1] - skill.t[0])
    lower, upper, vmax, planes = _bounds(constraints, robot, dt)
    solver = "daqp" if constraints else "analytic"
    greedy = reproduce(skill, robot, o, solver=solver, space=space, constraints=constraints, theta0=theta0, damping=damping,
                       max_precision=max_precision)
    hz = _Horizon(skill, robot, o, space, damping if space == "joint" else 0.0, greedy.theta[0], max_precision)
    z = hz.z_of(greedy.theta)
    H0, D0 = hz.objective(z)
    history = [H0 + D0]
    if method == "qp":
        z, status = _sqp(hz, z, lower, upper, vmax, planes, iterations, qp_solver, tol, history, verbose)
    else:
        z, status = _nlp(hz, z, lower, upper, vmax, planes, verbose)
    theta = np.vstack([hz.theta0, hz.theta(z)])
    x = robot.hands(theta)
    y = x - o
    H, _ = imitation_cost(skill, theta, x, y, max_precision)
    H_total, D_total = hz.objective(z)
    stats = {"method": method, "status": status, "H_greedy": H0, "objective_greedy": H0 + D0, "H_total": H_total,
             "objective": H_total + D_total, "history": history}
    proba = skill.hands()
    return Reproduction(skill.t.copy(), theta, x, y, (proba > 0.5).astype(float), proba, H, o, f"horizon-{method}", space, stats)


def _linear_constraints(hz, lower, upper, vmax, planes, z_lin, theta_lin, J_lin):
    """Sparse A z ∈ [lba, uba] for bounds, velocities and linearised half-spaces over all steps."""
    T1, nu, n = hz.T - 1, hz.nu, hz.robot.n_joints
    blocks, lo, hi = [], [], []
    S_blk = sp.kron(sp.eye(T1), sp.csr_matrix(hz.S))  # θ_1..T−1 = S_blk z + offset
    off = np.tile(hz.offset, T1)
    if lower is not None:
        blocks.append(S_blk)
        lo.append(np.tile(lower, T1) - off)
        hi.append(np.tile(upper, T1) - off)
    if vmax is not None:
        D = sp.eye(T1) - sp.eye(T1, k=-1)  # θ_j − θ_{j−1}
        blocks.append(sp.kron(D, sp.eye(n)) @ S_blk)
        first = np.zeros(T1 * n)
        first[:n] = hz.theta0 - hz.offset  # θ_1 − θ_0 = S u_1 + offset − θ_0: θ_0 enters the first difference
        lo.append(np.tile(-vmax, T1) + first)
        hi.append(np.tile(vmax, T1) + first)
    for k, normal, offset in planes:
        rows = sp.lil_matrix((T1, T1 * nu))
        bound = np.empty(T1)
        for j in range(T1):
            g = normal @ J_lin[j, 3 * k: 3 * k + 3] @ hz.S
            rows[j, j * nu:(j + 1) * nu] = g
            xh = hz.robot.hands(theta_lin[j])[3 * k: 3 * k + 3]
            bound[j] = offset - normal @ xh + g @ z_lin[j * nu:(j + 1) * nu]
        blocks.append(rows.tocsr())
        lo.append(bound)
        hi.append(np.full(T1, np.inf))
    if not blocks:
        return None, None, None
    return sp.vstack(blocks).tocsc(), np.concatenate(lo), np.concatenate(hi)


def _quadratic_model(hz, z):
    """Gauss–Newton model ½ Δᵀ P Δ + qᵀ Δ of the objective at z (P block diagonal + banded damping)."""
    tg, robot, T1, nu = hz.tg, hz.robot, hz.T - 1, hz.nu
    theta = hz.theta(z)
    x, J = robot.hands_and_jacobian(theta)
    P_blocks, q = [], np.zeros(T1 * nu)
    A_th, A_x, A_y = tg.A["theta"], tg.A["x"], tg.A["y"]
    for j in range(T1):
        s = j + 1
        Mt = A_th.T @ hz.S
        rt = (theta[j] - tg.mean["theta"]) @ A_th - tg.xi_hat["theta"][s]
        Mx = A_x.T @ J[j] @ hz.S
        rx = (x[j] - tg.mean["x"]) @ A_x - tg.xi_hat["x"][s]
        My = A_y.T @ J[j] @ hz.S
        ry = (x[j] - hz.o - tg.mean["y"]) @ A_y - tg.xi_hat["y"][s]
        P = 2 * (Mt.T @ tg.W["theta"][s] @ Mt + Mx.T @ tg.W["x"][s] @ Mx + My.T @ tg.W["y"][s] @ My)
        q[j * nu:(j + 1) * nu] = 2 * (Mt.T @ tg.W["theta"][s] @ rt + Mx.T @ tg.W["x"][s] @ rx + My.T @ tg.W["y"][s] @ ry)
        P_blocks.append(0.5 * (P + P.T))
    P = sp.block_diag(P_blocks, format="csc")
    if hz.N is not None:
        D = sp.kron(sp.eye(T1) - sp.eye(T1, k=-1), sp.csr_matrix(hz.N @ hz.S))
        P = P + 2 * hz.damping * (D.T @ D)
        th_all = np.vstack([hz.theta0, theta])
        d = np.diff(th_all, axis=0) @ hz.N.T
        q = q + 2 * hz.damping * (D.T @ d.ravel())
    return P.tocsc(), q, theta, J


def _to_casadi(M):
    M = sp.csc_matrix(M)
    return ca.DM(ca.Sparsity(M.shape[0], M.shape[1], M.indptr.tolist(), M.indices.tolist()), M.data.tolist())


def _sqp(hz, z, lower, upper, vmax, planes, iterations, qp_solver, tol, history, verbose):
    status = "iteration limit"
    for it in range(iterations):
        P, q, theta, J = _quadratic_model(hz, z)
        A, lba, uba = _linear_constraints(hz, lower, upper, vmax, planes, z, theta, J)
        if A is None:
            # no constraints: the step is the sparse (banded) Newton system P Δ = −q
            delta = spla.spsolve(P, -q)
        else:
            # in the increment Δ: A (z + Δ) ∈ [lba, uba]
            Az = A @ z
            opts = {"verbose": False, "error_on_fail": False}
            if qp_solver == "osqp":
                opts["osqp"] = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 20000, "polishing": False, "verbose": False}
            elif qp_solver == "qpoases":
                opts["printLevel"] = "none"
            scale = float(np.abs(P.diagonal()).max()) or 1.0
            conic = ca.conic("horizon", qp_solver, {"h": _to_casadi(P).sparsity(), "a": _to_casadi(A).sparsity()}, opts)
            sol = conic(h=_to_casadi(P / scale), g=ca.DM(q / scale), a=_to_casadi(A), lba=ca.DM(lba - Az),
                        uba=ca.DM(np.minimum(uba - Az, 1e20)))
            if not conic.stats().get("success", True):
                status = f"QP failed at iteration {it}: {conic.stats().get('return_status')}"
                break
            delta = np.array(sol["x"]).ravel()
        current = history[-1]
        alpha, accepted = 1.0, False
        while alpha > 1e-4:
            trial = z + alpha * delta
            value = sum(hz.objective(trial))
            if value <= current - 1e-12 * abs(current) or (value <= current and alpha == 1.0):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            status = f"converged (no descent at iteration {it})"
            break
        z = trial
        history.append(value)
        if verbose:
            print(f"SQP {it}: objective {value:.6g} (step {alpha:g})")
        if current - value <= tol * max(abs(current), 1.0):
            status = f"converged at iteration {it}"
            break
    return z, status


def _nlp(hz, z0, lower, upper, vmax, planes, verbose):
    tg, robot, T1, nu = hz.tg, hz.robot, hz.T - 1, hz.nu
    fk = casadi_kinematics(robot).map(T1)
    Z = ca.MX.sym("z", nu * T1)
    U = ca.reshape(Z, nu, T1)  # column j: u_{j+1}
    TH = ca.mtimes(ca.DM(hz.S), U) + ca.repmat(ca.DM(hz.offset), 1, T1)
    X, _ = fk(TH)
    cost = 0
    for name, V in (("theta", TH), ("x", X), ("y", X - ca.repmat(ca.DM(hz.o), 1, T1))):
        A = ca.DM(tg.A[name])
        R = ca.mtimes(A.T, V - ca.repmat(ca.DM(tg.mean[name]), 1, T1)) - ca.DM(tg.xi_hat[name][1:].T)
        for j in range(T1):
            cost += ca.bilin(ca.DM(tg.W[name][j + 1]), R[:, j], R[:, j])
    TH_all = ca.horzcat(ca.DM(hz.theta0), TH)
    dTH = TH_all[:, 1:] - TH_all[:, :-1]
    if hz.N is not None:
        dN = ca.mtimes(ca.DM(hz.N), dTH)
        cost += hz.damping * ca.sumsqr(dN)
    g, lbg, ubg = [], [], []
    if lower is not None:
        g.append(ca.vec(TH))
        lbg.append(np.tile(lower, T1))
        ubg.append(np.tile(upper, T1))
    if vmax is not None:
        g.append(ca.vec(dTH))
        lbg.append(np.tile(-vmax, T1))
        ubg.append(np.tile(vmax, T1))
    for k, normal, offset in planes:
        g.append(ca.mtimes(ca.DM(normal).T, X[3 * k: 3 * k + 3, :]).T)
        lbg.append(np.full(T1, offset))
        ubg.append(np.full(T1, np.inf))
    nlp = {"x": Z, "f": cost}
    if g:
        nlp["g"] = ca.vertcat(*g)
    opts = {"ipopt.print_level": 5 if verbose else 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-10,
            "ipopt.max_iter": 300, "ipopt.warm_start_init_point": "yes", "ipopt.mu_strategy": "adaptive",
            }
    solver = ca.nlpsol("horizon", "ipopt", nlp, opts)
    args = {"x0": z0}
    if g:
        args.update(lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    sol = solver(**args)
    status = solver.stats()["return_status"]
    z = np.array(sol["x"]).ravel()
    if sum(hz.objective(z)) > sum(hz.objective(z0)):  # never worse than the greedy start
        return z0, f"{status} (no improvement; greedy kept)"
    return z, status

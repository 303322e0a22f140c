"""Whole-horizon optimisation of the imitation metric (beyond the paper's greedy step), with casadi.

The greedy controller of VI-C minimises each step's H given where the previous step left the robot.
Here all T − 1 postures are optimised at once for the total Σ_j H_j (eq. 12 at every step, with the
exact forward kinematics), subject to the same constraints as the greedy controller at every step,
taken through their public protocol (:class:`pbdqp.qp.Constraint`: rows linear in the step unknown,
built at a linearisation point; ``rate`` constraints bound θ_j − θ_{j−1}), so a user's own
constraint works here too:

- ``method="qp"``: sequential QP. The kinematics are linearised around the current trajectory
  (starting from the greedy rollout), which makes the total H a quadratic whose Hessian is block
  diagonal (H_j depends on θ_j alone) plus the banded coupling of the velocity terms; one sparse QP
  over all steps is solved by one of pbdqp's QP backends (piqp's sparse interior point by default,
  any sparse solver of qpsolvers as it is, or a casadi ``conic`` plugin such as hpipm), the step is
  accepted by a backtracking line search on the exact objective, and this is repeated.
- ``method="nlp"``: the exact objective, the forward kinematics as a casadi expression graph built
  from the robot's kinematic tree (:func:`pbdqp.kinematics.symbolic.casadi_kinematics`), solved by
  ipopt from the greedy rollout. The constraints enter linearised at the current trajectory, and
  ipopt is re-run from its solution, re-linearised there, until every constraint holds at the
  solution itself, or until a round no longer halves the violation (linear constraints such as
  joint and velocity limits hold after the first run, to ipopt's relaxation of bounds, 1e-8).

The decision variables are the latent joint coordinates ξ^θ_j (``space="latent"``) or all joint
angles θ_j (``space="joint"``, with the same damping of never-demonstrated directions as the greedy
controller, on θ_j − θ_{j−1}).

Tasks of one's own (``extra_tasks``, :class:`pbdqp.qp.Task`) are added to the total as the greedy
step builds them: at every step j the task's residual M u_j − c is taken from the
:class:`~pbdqp.qp.StepState` at θ_{j−1} of the trajectory, with u_j = z_j − z_{j−1} the step's
unknown, and Σ_j (M u_j − c)ᵀ W (M u_j − c) joins the objective (``method="qp"``: the residuals are
re-taken at every re-linearisation, so at the solution they are the trajectory's own).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Sequence

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike
import qpsolvers

import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..kinematics.symbolic import casadi_kinematics
from ..errors import SolverError
from ..qp.problem import StepProblem, stack_constraints
from ..qp.solvers import REGISTRY, Solver
from ..qp.space import HOMING, DecisionSpace, homing_of
from ..qp.state import StepState
from ..qp.collisions import Collisions
from ..util.checks import finite_array
from .context import context, frame_views
from .outcome import extrapolation
from .metric import MAX_PRECISION, step_costs, targets
from .prepared import DEFAULT_SPACE, motion_constraints
from .phase import MAX_DURATION, on_clock
from .plan import skill_plan
from .reproduction import Reproduction, judged_reproduction, reproduce

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..learning.model import Skill

METHODS = ("qp", "nlp")

#: The settings of the whole horizon's QP per backend, over pbdqp's step defaults
#: (:data:`pbdqp.qp.DEFAULT_SETTINGS`). piqp at 1e-11, not the steps' 1e-12: at 1e-12 it finds no
#: solution of a horizon of 2079 unknowns and 16 423 rows (the Panda with a wall, which clarabel
#: solves), at 1e-11 it does (27 iterations, 0.12 s), and on chess its step is daqp's to 8.5e-7 rad
#: (at 1e-10 and 1e-9: 5.1e-5). osqp's ADMM at 1e-9, what casadi's osqp ran here before.
HORIZON_SETTINGS = {
    "piqp": {"eps_abs": 1e-11, "eps_rel": 1e-11},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": False, "max_iter": 20000, "verbose": False},
}

#: The backend an SQP iteration's QP goes to when the chosen one finds no solution of it.
FALLBACK = "clarabel"


class _Horizon:
    """Objective pieces of the whole trajectory, in the decision variables z = (u_1 … u_{T−1})."""

    def __init__(self, skill, robot, ctx, space, damping, theta0, max_precision, extra_tasks=(), phases=None, t=None,
                 homing=HOMING):
        # the paper's metric H (eq. 12) summed over the horizon; the greedy start is the controller's
        # (with the weights of pbdqp.control.agreement at the end), its phase the horizon's timing:
        # the targets at the greedy start's phases (the skill's steps when nothing held it back)
        tg = targets(skill, max_precision).posed(ctx.rotations[0])
        paced = not on_clock(phases, skill.T)
        self.tg = tg = tg.at(phases) if paced else tg
        self.phases = np.arange(tg.T, dtype=float) if phases is None else np.asarray(phases, float)  # each step's skill step
        self.o = ctx.origins[0]  # the frames' origins per hand: y = E x − o in the posed targets
        self.robot, self.space, self.T, self.t = robot, space, tg.T, skill.t if t is None else np.asarray(t, float)
        self.decision = DecisionSpace(space, tg.A["theta"], damping, homing)
        self.S = self.decision.S
        # θ = S z + offset; in the latent space the offset keeps θ_0's part off the latent subspace
        # (a measured start posture is not projected: the whole trajectory carries it)
        self.offset = np.zeros(robot.n_joints) if space == "joint" else \
            tg.mean["theta"] + (theta0 - tg.mean["theta"]) - self.S @ (self.S.T @ (theta0 - tg.mean["theta"]))
        self.nu = self.decision.n_u
        self.theta0 = np.asarray(theta0, float)
        self.damping = self.decision.damping
        self.N = self.decision.null_projector if self.damping > 0 else None
        # the damping's residual per step (:meth:`damping_residuals`; g the homing,
        # :class:`pbdqp.qp.tasks.DampingTask`, with θ_j free as well)
        self.keep = 1.0 - self.decision.homing
        self.home = self.decision.homing * tg.mean["theta"]
        self.extra = StepProblem(list(extra_tasks)) if extra_tasks else None

    def damping_residuals(self, th):
        """(T − 1, n_joints) the damping task's residual at every step of the postures θ_0..θ_{T−1}
        (T, n_joints): N θ_j − (1 − g) N θ_{j−1} − g N θ̄ (the greedy step's N θ̇ − g N(θ̄ − θ_{j−1}))."""
        return (th[1:] - self.keep * th[:-1] - self.home) @ self.N.T

    def theta(self, z):
        """Postures θ_1..θ_{T−1} (T − 1, n_joints) of the decision vector z."""
        return z.reshape(self.T - 1, self.nu) @ self.S.T + self.offset

    def coordinates(self, theta):
        """The decision coordinates (..., n_u) of postures θ (..., n_joints)."""
        if self.space == "latent":
            return (theta - self.offset) @ self.S
        return np.array(theta, dtype=float)

    def z_of(self, theta):
        """The decision vector of postures θ (T, n_joints) (θ_0 is fixed and left out)."""
        return self.coordinates(theta[1:]).ravel()

    def state(self, j, k, theta_all, x_all, J_all, hold=True):
        """The StepState of step j built at posture k of θ_0..θ_{T−1} (T, n_joints), with their hands
        (T, 3 n_hands) and Jacobians (T, 3 n_hands, n_joints): k = j − 1 is the greedy step's own."""
        return StepState(j, theta_all[k], x_all[k], J_all[k], self.decision, self.tg.latent(theta_all[k], x_all[k], self.o),
                         self.tg, self.robot, float(self.t[j] - self.t[j - 1]), np.zeros(len(self.o)), hold=hold,
                         phase=float(self.phases[j]))

    def extra_residuals(self, z):
        """Per step j = 1..T−1 the extra tasks' [(M, c, W)] at θ_{j−1} of z, and the decision steps
        u_j = z_j − z_{j−1} (T − 1, n_u)."""
        th = np.vstack([self.theta0, self.theta(z)])
        x, J = self.robot.hands_and_jacobian(th)
        Z = np.vstack([self.coordinates(self.theta0)[None], z.reshape(self.T - 1, self.nu)])
        return [self.extra.residuals(self.state(j, j - 1, th, x, J)) for j in range(1, self.T)], np.diff(Z, axis=0)

    def objective(self, z):
        """(total H over steps 1..T−1, damping and extra tasks' terms) with the exact kinematics."""
        th = np.vstack([self.theta0, self.theta(z)])
        x = self.robot.hands(th)
        H = step_costs(self.tg, th, x, self.tg.y(x, self.o))
        rest = 0.0
        if self.N is not None:
            rest = self.damping * float((self.damping_residuals(th) ** 2).sum())
        if self.extra is not None:
            residuals, U = self.extra_residuals(z)
            for terms, u in zip(residuals, U):
                for M, c, W in terms:
                    r = M @ u - c
                    rest += float(r @ W @ r)
        return float(H[1:].sum()), rest


def optimize_trajectory(skill: Skill, robot: Robot, object_position: ArrayLike | None, constraints: Sequence = (),
                        method: str = "qp", space: str = DEFAULT_SPACE, theta0: ArrayLike | None = None, damping: float = 1e4,
                        iterations: int = 30, solver: str = "piqp",
                        max_precision: float = MAX_PRECISION, tol: float = 1e-9, verbose: bool = False,
                        frames: dict | None = None, limits: bool = True, qp_solver: str | None = None,
                        extra_tasks: Sequence = (), phase: bool = True, max_duration: float = MAX_DURATION,
                        start: ArrayLike | None = None, start_phase: ArrayLike | None = None) -> Reproduction:
    """Optimise all T − 1 steps at once for the total imitation metric (see module docstring).

    Parameters
    ----------
    skill, robot, object_position, space, theta0, damping, frames : as :func:`pbdqp.reproduce`
    constraints : any :class:`pbdqp.qp.Constraint` (JointLimits, VelocityLimits, HalfSpace,
        LinearInequality, your own), enforced at every step
    limits : as :func:`pbdqp.reproduce` (default True: the robot's joint, velocity and acceleration
        limits; the acceleration bound holds both ways here, abs(Δθ̇) ≤ a dt, the arm at rest before the
        first step)
    method : "qp" (sequential sparse QP, each solved by ``solver``) or "nlp" (ipopt, exact kinematics)
    iterations : sequential-QP iterations (re-linearisations) for ``method="qp"``
    solver : the QP backend of ``method="qp"``: a name of :func:`pbdqp.qp.solvers.available_solvers`
        ("piqp", the default: its sparse interior point answers the whole horizon's QP in tens of
        milliseconds; "clarabel", "osqp", "daqp", ...; qpsolvers' sparse backends take P, G and A
        sparse, the dense ones made dense) or a casadi conic plugin ("hpipm", "qpoases"); ``solver=``
        as in every entry point
    qp_solver : the former name of ``solver`` (deprecated: a DeprecationWarning; both given is an error)
    phase, max_duration : as :func:`pbdqp.reproduce`, for the greedy start: the horizon keeps the
        greedy start's phase (its N postures, aimed at the targets at its phases; N = T when nothing
        held the arm back) and optimises the postures for that timing (the phase is the start's, not
        a decision variable)
    extra_tasks : tasks of your own (:class:`pbdqp.qp.Task`) added to the total imitation metric and the
        damping, each step's residual taken as the greedy step builds it (see module docstring); the
        greedy start is ``reproduce(..., extra_tasks=extra_tasks)``. ``method="qp"`` only (the exact
        objective of ``"nlp"`` is a casadi graph, which a Python task cannot join: refused by name)
    start : (N, n_joints) radians, a trajectory to start from instead of the greedy reproduction
        (e.g. a planned detour, :func:`pbdqp.planning.detour`), a skill step apart; its first
        posture is θ_0 (``theta0`` is not given with it); on the skill's clock (N = T, posture j
        aimed at step j) unless ``start_phase`` gives the step (N,) each posture is aimed at
        (non-decreasing from 0 to T − 1, fractional steps taking the targets between: a stretch
        given more postures than the skill's steps goes slower there). With
        :class:`pbdqp.qp.Collisions` among the constraints and a start clear of them, a step of the
        sequential QP is taken only where every posture keeps the margin (the line search halves it
        otherwise: the distance rows are linear in θ, the distances are not).

    Returns
    -------
    Reproduction whose ``stats`` hold the start's total H ("H_greedy", or "H_start" for a given
    ``start``), the final total ("H_total"), the objective history and the solver's status.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    extra_tasks = list(extra_tasks)
    if extra_tasks and method != "qp":
        raise ValueError("optimize_trajectory(extra_tasks=...) needs method='qp': the exact objective of method='nlp' "
                         "is a casadi expression graph, which a Python task's residual cannot join")
    if qp_solver is not None:
        if solver != "piqp":
            raise TypeError("optimize_trajectory takes solver= (qp_solver= is its former name), not both")
        warnings.warn("optimize_trajectory(qp_solver=...) is now solver=...", DeprecationWarning, stacklevel=2)
        solver = qp_solver
    if method == "qp" and solver not in REGISTRY and not ca.has_conic(solver):
        raise ValueError(f"unknown or uninstalled QP solver {solver!r} for the whole horizon; available: "
                         f"{', '.join(REGISTRY)} and casadi's conic plugins (hpipm, qpoases, ...)")
    if start is None:
        if start_phase is not None:
            raise TypeError("start_phase= goes with start=")
        constraints, ctx, greedy, hz, z = _greedy_start(skill, robot, object_position, constraints, space, theta0, damping,
                                                        max_precision, frames, limits, extra_tasks, phase, max_duration)
        phases, outside, begun = greedy.phase, greedy.extrapolation, "greedy"
    else:
        if theta0 is not None:
            raise TypeError("optimize_trajectory takes start= (its first posture is θ_0) or theta0=, not both")
        start = finite_array("start", start, ndim=2)
        phases = np.arange(skill.T, dtype=float) if start_phase is None else finite_array("start_phase", start_phase, ndim=1)
        if start.shape != (len(phases), robot.n_joints):
            raise ValueError(f"start must be ({len(phases)}, {robot.n_joints}): a posture per step of the "
                             f"{'skill' if start_phase is None else 'start_phase'} for {robot.n_joints} joints, got shape {start.shape}")
        if phases[0] != 0 or phases[-1] != skill.T - 1 or np.any(np.diff(phases) < 0):
            raise ValueError(f"start_phase must rise from 0 to the skill's last step {skill.T - 1} without going back")
        constraints = motion_constraints(robot, constraints, limits)
        ctx = context(skill, robot.n_hands, object_position, frames)
        dt = float(skill.t[1] - skill.t[0])
        hz = _Horizon(skill, robot, ctx, space, damping if space == "joint" else 0.0, start[0], max_precision, extra_tasks, phases,
                      skill.t[0] + dt * np.arange(len(phases)), homing_of(constraints))
        z = hz.z_of(start)
        outside = extrapolation(skill_plan(skill, robot.hand_names, max_precision).boxes, ctx.o, ctx.frames, start[0],
                                robot.joint_names, robot.hand_names)
        outside, begun = (None if outside is None else outside[0]), "start"
    o = ctx.o[0]
    H0, D0 = hz.objective(z)
    history = [H0 + D0]
    if method == "qp":
        z, status = _sqp(hz, z, constraints, iterations, solver, tol, history, verbose, _keeps_clear(hz, z, constraints))
    else:
        z, status = _nlp(hz, z, constraints, verbose)
    theta = np.vstack([hz.theta0, hz.theta(z)])
    x = robot.hands(theta)
    y = frame_views(x, ctx)
    sp = skill_plan(skill, robot.hand_names, max_precision)
    H = step_costs(sp.tg.at(phases), theta, x, y)
    H_total, D_total = hz.objective(z)
    stats = {"method": method, "status": status, f"H_{begun}": H0, f"objective_{begun}": H0 + D0, "H_total": H_total,
             "objective": H_total + D_total, "history": history}
    return judged_reproduction(sp, robot, constraints, theta, x, y, H, phases, o, f"horizon-{method}", space, stats, ctx.one(), outside)


def _keeps_clear(hz, z, constraints):
    """The test a step of the sequential QP must pass with :class:`Collisions` among the
    constraints: every posture keeps each one's margin (the fitted balls' compiled distances), when
    the start ``z`` does (a start within a margin is not held to it); None otherwise."""
    collisions = [c for c in constraints if isinstance(c, Collisions)]
    # which pairs of a held (or put-down) object give rows at θ_1..θ_{T−1} (made once: the phases stay)
    on = [c.active_pairs(hz.phases[1:]) if c.held is not None else None for c in collisions]

    def clear(z):
        theta = hz.theta(z)
        for c, active in zip(collisions, on):
            near = c.clearances(theta, held=active is not None)
            if active is not None:
                near[:, :active.shape[1]][~active] = np.inf
            if float(near.min(initial=np.inf)) < c.margin:
                return False
        return True

    return clear if collisions and clear(z) else None


def _greedy_start(skill, robot, object_position, constraints, space, theta0, damping, max_precision, frames, limits,
                  extra_tasks=(), phase=True, max_duration=MAX_DURATION):
    """(constraints kept, the context, the greedy reproduction, its _Horizon, its decision vector z):
    where the whole-horizon optimisation starts."""
    constraints = motion_constraints(robot, constraints, limits)
    ctx = context(skill, robot.n_hands, object_position, frames)
    greedy = reproduce(skill, robot, object_position, solver="daqp" if constraints else "analytic", space=space, constraints=constraints,
                       theta0=theta0,
                       damping=damping, max_precision=max_precision, frames=frames, limits=False, extra_tasks=extra_tasks,
                       phase=phase, max_duration=max_duration)
    hz = _Horizon(skill, robot, ctx, space, damping if space == "joint" else 0.0, greedy.theta[0], max_precision, extra_tasks,
                  greedy.phase, greedy.t, homing_of(constraints))
    return constraints, ctx, greedy, hz, hz.z_of(greedy.theta)


def horizon_qp(skill: Skill, robot: Robot, object_position: ArrayLike | None, constraints: Sequence = (), space: str = DEFAULT_SPACE,
               theta0: ArrayLike | None = None, damping: float = 1e4, max_precision: float = MAX_PRECISION,
               frames: dict | None = None, limits: bool = True) -> qpsolvers.Problem:
    """The first QP of :func:`optimize_trajectory`'s ``method="qp"``, as a ``qpsolvers.Problem``:
    min ½ ΔᵀPΔ + qᵀΔ over the increment Δ ((N − 1) n_u,) of every step's decision at once, from the
    greedy reproduction (the Gauss–Newton model of the whole-horizon objective, P banded and
    sparse), subject to the constraints linearised there as G Δ ≤ h (and A Δ = b for equalities);
    P, G and A are ``scipy.sparse`` CSC matrices. The arguments are optimize_trajectory's (its
    phase on, no extra tasks). For comparing QP backends on a large sparse problem
    (:mod:`pbdqp.benchmarking`); its solution is the SQP's first step."""
    constraints, _, _, hz, z = _greedy_start(skill, robot, object_position, constraints, space, theta0, damping, max_precision,
                                             frames, limits)
    P, q, theta, x, J = _quadratic_model(hz, z)
    return _problem(P, q, *_linear_constraints(hz, constraints, z, theta, x, J))


def _problem(P, q, C, lo, hi) -> qpsolvers.Problem:
    """min ½ ΔᵀPΔ + qᵀΔ subject to lo ≤ C Δ ≤ hi as a ``qpsolvers.Problem``: the rows with one finite
    side as G Δ ≤ h (upper sides, then lower ones negated), those with lo = hi as A Δ = b; G and A
    ``scipy.sparse`` CSC matrices (C None: no constraints)."""
    if C is None:
        return qpsolvers.Problem(P, q)
    C = sp.csr_matrix(C)
    eq = np.isfinite(lo) & np.isfinite(hi) & (lo == hi)
    upper, lower = np.isfinite(hi) & ~eq, np.isfinite(lo) & ~eq
    G = sp.vstack([C[upper], -C[lower]]).tocsc()
    h = np.concatenate([hi[upper], -lo[lower]])
    A, b = (sp.csc_matrix(C[eq]), lo[eq]) if eq.any() else (None, None)
    return qpsolvers.Problem(P, q, G, h, A, b)


def _linear_constraints(hz, constraints, z_lin, theta_lin, x_lin, J_lin):
    """Sparse rows C Δ ∈ [lo, hi] in the increment Δ of the decision vector around z_lin.

    Every constraint is asked, through its public protocol, for its rows at each step: a posture
    constraint at step j is built at θ̄ = θ_j(z_lin) and bounds Δ_j; a ``rate`` constraint is built
    at θ_{j−1}(z_lin) and bounds the step u_j = z_j − z_{j−1} (+ Δ_j − Δ_{j−1}), z_0 fixed at θ_0.
    Returns (None, None, None) without constraints.
    """
    if not constraints:
        return None, None, None
    ramps = [c for c in constraints if c.acceleration_bounds(hz.robot) is not None]
    constraints = [c for c in constraints if c.acceleration_bounds(hz.robot) is None]
    T1, nu = hz.T - 1, hz.nu
    Z = np.vstack([hz.coordinates(hz.theta0)[None], z_lin.reshape(T1, nu)])  # z_0..z_{T−1}
    th_all = np.vstack([hz.theta0, theta_lin])
    x0, J0 = hz.robot.hands_and_jacobian(hz.theta0)
    x_all, J_all = np.vstack([x0, x_lin]), np.concatenate([J0[None], J_lin])
    rows, cols, vals, lo, hi = [], [], [], [], []  # the step rows as (row, column, value) triplets
    m_all = 0
    block = np.arange(nu)
    for j in range(1, T1 + 1):
        for rate, group in ((False, [c for c in constraints if not c.rate]), (True, [c for c in constraints if c.rate])):
            if not group:
                continue
            k = j - 1 if rate else j  # the linearisation point: θ_{j−1} for a step bound, θ_j for a posture bound
            state = hz.state(j, k, th_all, x_all, J_all, hold=False)  # strict rows: the plan must keep every margin
            for (G, h, _), kind in ((stack_constraints(group, state, "inequalities"), "in"),
                                    (stack_constraints(group, state, "equalities"), "eq")):
                if G is None:
                    continue
                m = G.shape[0]
                r = np.repeat(m_all + np.arange(m), nu)
                rows.append(r)
                cols.append(np.tile((j - 1) * nu + block, m))
                vals.append(G.ravel())
                bound = h.copy()
                if rate:
                    if j >= 2:
                        rows.append(r)
                        cols.append(np.tile((j - 2) * nu + block, m))
                        vals.append(-G.ravel())
                    bound = bound - G @ (Z[j] - Z[j - 1])
                m_all += m
                hi.append(bound)
                lo.append(bound.copy() if kind == "eq" else np.full(m, -np.inf))
    blocks = [sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m_all, T1 * nu))] \
        if m_all else []
    for c in ramps:
        row, low, high = _acceleration_rows(hz, c.acceleration_bounds(hz.robot), z_lin)
        blocks.append(row)
        lo.append(low)
        hi.append(high)
    if not blocks:
        return None, None, None
    return sp.vstack(blocks).tocsc(), np.concatenate(lo), np.concatenate(hi)


def _acceleration_rows(hz, max_acceleration, z_lin):
    """Rows C Δ ∈ [lo, hi] of |θ̇_j − θ̇_{j−1}| ≤ a dt_j at every step j, with θ̇_j = S (z_j − z_{j−1}) / dt_j
    and θ̇_0 = 0 (the arm at rest before the first step): exact (linear in z). The whole horizon
    plans its braking, so here the bound holds both ways (the greedy step may always brake,
    :class:`pbdqp.qp.AccelerationLimits`)."""
    T1, S = hz.T - 1, sp.csr_matrix(hz.S)
    dt = np.diff(hz.t)
    n = S.shape[0]
    scale = sp.diags(np.repeat(1.0 / dt, n))
    V = scale @ sp.kron(sp.eye(T1) - sp.eye(T1, k=-1), S)  # θ̇_1..θ̇_{T−1} from z_1..z_{T−1}
    c_v = np.zeros(T1 * n)
    c_v[:n] = -(hz.S @ hz.coordinates(hz.theta0)) / dt[0]  # z_0 is fixed
    D = sp.eye(T1 * n) - sp.kron(sp.eye(T1, k=-1), sp.eye(n))  # θ̇_j − θ̇_{j−1}
    C = (D @ V).tocsr()
    now = C @ z_lin + D @ c_v
    bound = np.concatenate([max_acceleration * d for d in dt])
    return C, -bound - now, bound - now


def _quadratic_model(hz, z):
    """Gauss–Newton model ½ Δᵀ P Δ + qᵀ Δ of the objective at z (P block diagonal + banded damping)."""
    tg, robot, T1, nu = hz.tg, hz.robot, hz.T - 1, hz.nu
    theta = hz.theta(z)
    x, J = robot.hands_and_jacobian(theta)
    P_blocks, q = [], np.zeros(T1 * nu)
    xi = tg.latent(theta, x, hz.o)
    Mt = tg.A["theta"].T @ hz.S
    for j in range(T1):
        s = j + 1
        rt, rx, ry = (xi[k][j] - tg.xi_hat[k][s] for k in ("theta", "x", "y"))
        Mx = hz.decision.hand_map(tg.A["x"], J[j])
        My = hz.decision.hand_map(tg.A["y"], np.concatenate([J[j]] * tg.n_frames))  # the exact ∂ξ^y/∂u, y = E x − o
        P = 2 * (Mt.T @ tg.W["theta"][s] @ Mt + Mx.T @ tg.W["x"][s] @ Mx + My.T @ tg.W["y"][s] @ My)
        q[j * nu:(j + 1) * nu] = 2 * (Mt.T @ tg.W["theta"][s] @ rt + Mx.T @ tg.W["x"][s] @ rx + My.T @ tg.W["y"][s] @ ry)
        P_blocks.append(0.5 * (P + P.T))
    P = sp.block_diag(P_blocks, format="csc")
    if hz.N is not None:
        D = sp.kron(sp.eye(T1) - hz.keep * sp.eye(T1, k=-1), sp.csr_matrix(hz.N))
        P = P + 2 * hz.damping * (D.T @ D)
        d = hz.damping_residuals(np.vstack([hz.theta0, theta]))
        q = q + 2 * hz.damping * (D.T @ d.ravel())
    if hz.extra is not None:
        P_extra, q_extra = _extra_model(hz, z)
        P, q = P + P_extra, q + q_extra
    return P.tocsc(), q, theta, x, J


def _extra_model(hz, z):
    """Gauss–Newton model (P, q) of the extra tasks' Σ_j (M u_j − c)ᵀ W (M u_j − c) in the increment Δ
    of z (u_j + Δ_j − Δ_{j−1}, Δ_0 = 0), with M, c and W taken at z."""
    T1, nu = hz.T - 1, hz.nu
    residuals, U = hz.extra_residuals(z)
    rows, weights, r = [], [], []
    for j, (terms, u) in enumerate(zip(residuals, U)):
        for M, c, W in terms:
            B = sp.lil_matrix((M.shape[0], T1 * nu))
            B[:, j * nu:(j + 1) * nu] = M
            if j >= 1:
                B[:, (j - 1) * nu: j * nu] = -M
            rows.append(B.tocsr())
            weights.append(0.5 * (W + W.T))
            r.append(M @ u - c)
    B, W = sp.vstack(rows).tocsr(), sp.block_diag(weights, format="csr")
    BW = B.T @ W
    return 2 * (BW @ B), 2 * (BW @ np.concatenate(r))


def _to_casadi(M):
    M = sp.csc_matrix(M, copy=True)
    M.sum_duplicates()  # casadi's compressed columns need sorted, unique row indices
    return ca.DM(ca.Sparsity(M.shape[0], M.shape[1], M.indptr.tolist(), M.indices.tolist()), M.data.tolist())


def _sqp(hz, z, constraints, iterations, qp_solver, tol, history, verbose, feasible=None):
    """Sequential QP from z; a trial step is accepted where it lowers the exact objective (and passes
    ``feasible``, when given), halving it otherwise. An iteration whose QP the backend finds no
    solution of is given to :data:`FALLBACK`, and so are the iterations after it (their QPs differ
    little: piqp, failing, spends its whole iteration budget, 2 s a QP on chess with a task of one's
    own weighted 1e5, where clarabel answers in 0.4 s); the status says so. Returns (z, status)."""
    status, fallbacks, backend = "iteration limit", 0, qp_solver
    for it in range(iterations):
        P, q, theta, x, J = _quadratic_model(hz, z)
        A, lba, uba = _linear_constraints(hz, constraints, z, theta, x, J)
        if A is None:
            # no constraints: the step is the sparse (banded) Newton system P Δ = −q
            delta = spla.spsolve(P, -q)
        elif qp_solver in REGISTRY:  # pbdqp's own backends (qpsolvers' sparse ones take P, G and A as they are)
            problem = _problem(P, q, A, lba, uba)
            try:
                delta = Solver(backend, settings=HORIZON_SETTINGS.get(backend)).solve(problem).u
                fallbacks += backend != qp_solver
            except SolverError as exc:
                if backend == FALLBACK or FALLBACK not in REGISTRY:
                    status = f"QP failed at iteration {it}: {exc}"
                    break
                try:  # a second interior point: piqp at 1e-11 now and then finds no solution of an ill-scaled step
                    delta = Solver(FALLBACK, settings=HORIZON_SETTINGS.get(FALLBACK)).solve(problem).u
                    fallbacks, backend, first_failure = fallbacks + 1, FALLBACK, it
                except SolverError:
                    status = f"QP failed at iteration {it}: {exc} (and {FALLBACK}'s)"
                    break
        else:  # a casadi conic plugin (hpipm, qpoases, ...)
            opts = {"verbose": False, "error_on_fail": False}
            if qp_solver == "qpoases":
                opts["printLevel"] = "none"
            scale = float(np.abs(P.diagonal()).max()) or 1.0
            conic = ca.conic("horizon", qp_solver, {"h": _to_casadi(P).sparsity(), "a": _to_casadi(A).sparsity()}, opts)
            sol = conic(h=_to_casadi(P / scale), g=ca.DM(q / scale), a=_to_casadi(A), lba=ca.DM(np.maximum(lba, -1e20)),
                        uba=ca.DM(np.minimum(uba, 1e20)))
            if not conic.stats().get("success", True):
                status = f"QP failed at iteration {it}: {conic.stats().get('return_status')}"
                break
            delta = np.array(sol["x"]).ravel()
        current = history[-1]
        alpha, accepted = 1.0, False
        while alpha > 1e-4:
            trial = z + alpha * delta
            value = sum(hz.objective(trial))
            if (value <= current - 1e-12 * abs(current) or (value <= current and alpha == 1.0)) and \
                    (feasible is None or feasible(trial)):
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
    if fallbacks:
        status = (f"{status} ({qp_solver} found no solution of the QP of iteration {first_failure}; {FALLBACK} answered it "
                  f"and the {fallbacks - 1} after it)")
    return z, status


def _nlp(hz, z0, constraints, verbose, rounds: int = 6, tol: float = 1e-9):
    tg, robot, T1, nu = hz.tg, hz.robot, hz.T - 1, hz.nu
    fk = casadi_kinematics(robot).map(T1)
    Z = ca.MX.sym("z", nu * T1)
    U = ca.reshape(Z, nu, T1)  # column j: u_{j+1}
    TH = ca.mtimes(ca.DM(hz.S), U) + ca.repmat(ca.DM(hz.offset), 1, T1)
    X, _ = fk(TH)
    cost = 0
    Y = ca.vertcat(*[X] * tg.n_frames) - ca.repmat(ca.DM(hz.o), 1, T1)  # y = E x − o, one block per frame
    for name, V in (("theta", TH), ("x", X), ("y", Y)):
        A = ca.DM(tg.A[name])
        R = ca.mtimes(A.T, V - ca.repmat(ca.DM(tg.mean[name]), 1, T1)) - ca.DM(tg.xi_hat[name][1:].T)
        for j in range(T1):
            cost += ca.bilin(ca.DM(tg.W[name][j + 1]), R[:, j], R[:, j])
    if hz.N is not None:
        TH_all = ca.horzcat(ca.DM(hz.theta0), TH)
        cost += hz.damping * ca.sumsqr(ca.mtimes(ca.DM(hz.N), TH_all[:, 1:] - hz.keep * TH_all[:, :-1]
                                                 - ca.repmat(ca.DM(hz.home), 1, T1)))
    opts = {"ipopt.print_level": 5 if verbose else 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-10,
            "ipopt.max_iter": 300, "ipopt.warm_start_init_point": "yes", "ipopt.mu_strategy": "adaptive",
            "ipopt.bound_relax_factor": IPOPT_BOUND_RELAX}
    # constraints on the hand positions (C x ≤ d) are exact in the casadi kinematics; the others enter
    # linearised at z_ref (rows C (Z − z_ref) ∈ [lo, hi]) and are re-linearised at each solution
    exact = [c for c in constraints if c.hand_rows(robot) is not None]
    linearised = [c for c in constraints if c.hand_rows(robot) is None]
    g_exact, ub_exact = [], []
    for c in exact:
        C, d = c.hand_rows(robot)
        g_exact.append(ca.vec(ca.mtimes(ca.DM(C), X)))  # step-major after vec: rows of step 1, step 2, ...
        ub_exact.append(np.tile(d, T1))
    z_ref, status, previous = z0, "not run", np.inf
    for r in range(rounds):
        g, lo, hi = list(g_exact), [np.full(len(u), -np.inf) for u in ub_exact], list(ub_exact)
        if linearised:
            theta, x, J = _linearisation(hz, z_ref)
            C, lo_lin, hi_lin = _linear_constraints(hz, linearised, z_ref, theta, x, J)
            violation = _violation(lo_lin, hi_lin)
            # met: within tol, or within ipopt's own relaxation of the bounds (it meets a row
            # c ≤ b as c ≤ b + relax · max(1, |b|)); or a round that did not halve the violation
            # (re-linearising gains nothing: the rows are linear, as joint and velocity limits are)
            bounds = np.abs(np.r_[lo_lin, hi_lin])
            largest = float(np.max(bounds, where=np.isfinite(bounds), initial=1.0))
            met = violation <= max(tol, 2 * IPOPT_BOUND_RELAX * largest)
            if r > 0 and (met or violation > 0.5 * previous):
                break
            previous = violation if r > 0 else np.inf
            g.append(ca.mtimes(_to_casadi(C), Z - ca.DM(z_ref)))
            lo.append(lo_lin)
            hi.append(hi_lin)
        elif r > 0:
            break
        nlp = {"x": Z, "f": cost}
        args = {"x0": z_ref}
        if g:
            nlp["g"] = ca.vertcat(*g)
            args.update(lbg=np.maximum(np.concatenate(lo), -1e20), ubg=np.minimum(np.concatenate(hi), 1e20))
        solver = ca.nlpsol("horizon", "ipopt", nlp, opts)
        sol = solver(**args)
        status = solver.stats()["return_status"]
        z_ref = np.array(sol["x"]).ravel()
    z = z_ref
    if linearised:  # the rows re-linearised at the solution must hold there (Δ = 0), or the greedy start is kept
        theta, x, J = _linearisation(hz, z)
        _, lo_lin, hi_lin = _linear_constraints(hz, linearised, z, theta, x, J)
        violation = _violation(lo_lin, hi_lin)
        if violation > 1e-6:
            return z0, f"{status}, but the constraints are violated by {violation:.3g} after {rounds} re-linearisations (greedy kept)"
    if sum(hz.objective(z)) > sum(hz.objective(z0)):  # never worse than the greedy start
        return z0, f"{status} (no improvement; greedy kept)"
    return z, status


#: ipopt's bound_relax_factor (its default): a row c ≤ b is met as c ≤ b + 1e-8 · max(1, |b|)
IPOPT_BOUND_RELAX = 1e-8


def _violation(lo, hi) -> float:
    """How far rows C Δ ∈ [lo, hi] are broken at Δ = 0 (0 when they hold there)."""
    return max(float(np.max(lo, initial=-np.inf)), float(np.max(-hi, initial=-np.inf)), 0.0)


def _linearisation(hz, z):
    """Postures θ_1..θ_{T−1}, their hands and Jacobians at the decision vector z."""
    theta = hz.theta(z)
    x, J = hz.robot.hands_and_jacobian(theta)
    return theta, x, J

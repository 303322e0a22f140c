"""The two engines of one controller step, behind one interface.

An engine is made for one pose of the targets (the frames' rotations) and called once per tick:
``engine(origins, odot, j, advance, seconds, velocity, lag, pace, wait)`` computes the step from the
posture written into ``engine.posture`` (the measured θ, radians) at the (fractional) skill step j
(the phase) towards the phase that posture lets the skill go to, at most ``advance`` skill steps
further (:mod:`pbdqp.control.phase`; exactly ``advance`` on the clock's ``pace``), ``seconds``
long, after a last command of joint velocity ``velocity`` (rad/s) that the measured posture lags by
``lag`` (θ less that command, radians), the frames' origins ``origins`` moving by ``odot`` per
step, the phase's wait state ``wait`` (4,) updated in place (:func:`pbdqp.control.phase.new_wait`).
It returns a :class:`Tick`.

- :class:`CompiledTick`: the rollout kernel run over one step (:class:`pbdqp.control.kernels.CompiledStep`),
  for the tasks of eq. 13 and the constraints that compile;
- :class:`PythonStep`: the step's problem built in Python with pinocchio's kinematics and solved by
  any backend (:class:`pbdqp.qp.Solver`), for every other case (your own tasks or constraints,
  slack, a fallback, backend settings).

Both are tested equal (tests/control/test_controller.py, test_limits.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleStepError, NotPositiveDefiniteError, SolverError
from ..kinematics.clearance import CORRECTIONS
from ..qp.lagrange import cholesky_solve, normal_equations, step_qp
from ..qp.slack import with_slack
from ..qp.state import StepState
from ..util.checks import finite_array
from . import kernels
from .metric import quadratic_cost
from .phase import next_phase


@dataclass
class Tick:
    """What one step gives: the command (n_joints,) radians, H of eq. 12 at the measured posture
    (against the targets of step j), the hands x (n_x,) at the measured posture, the solver's
    record (iterations, solve_time in s, n_active, active row names, status, slack violation) and
    the phase the command aims at (a skill step)."""

    command: np.ndarray
    H: float
    x: np.ndarray
    iterations: int
    solve_time: float
    n_active: int
    active: list
    status: str
    violation: float
    phase: float


def constraint_names(constraints) -> str:
    """The constraints' names for an error message."""
    return ", ".join(c.name for c in constraints) or "no constraints"


class CompiledTick:
    """The compiled engine: one step of the rollout kernel from the measured posture.

    Parameters
    ----------
    tg : the skill's posed targets (for H); weights : the controller's StepWeights; tree : the
    robot's KinematicTree; rows : the constraints' kernel arrays (:func:`kernels.constraint_arrays`);
    constraints : the constraints themselves (for messages); extras : the extra tasks'
    (terms, frames) of :func:`pbdqp.qp.compiled_step.compiled_extras`, or None
    """

    name = "numba"

    def __init__(self, tg, weights, tree, rows, constraints, extras=None):
        self.kernel = kernels.CompiledStep(tg, weights, tree, rows, extras)
        self.posture = self.kernel.th
        self.constraints = constraints

    def __call__(self, origins, odot, j, advance, seconds, velocity, lag, pace, wait) -> Tick:
        try:
            out = self.kernel(origins, odot, j, advance, seconds, velocity, lag, pace, wait)
        except (NotPositiveDefiniteError, InfeasibleStepError) as exc:
            raise InfeasibleStepError(f"{exc}; constraints: {constraint_names(self.constraints)}") from None
        if out is None:
            finite_array("theta_measured", self.posture, ndim=1)  # names the value that is not finite
        command, H, iterations, n_active, phase = out
        return Tick(command, H, self.kernel.X[0, 0].copy(), iterations, 0.0, n_active, [], "solved", 0.0, phase)


class PythonStep:
    """The Python engine: the step's QP built from the tasks and constraints at the measured posture.

    Parameters
    ----------
    robot : Robot; tg : the skill's posed targets (for H); tc : the controller's posed targets (the
    tasks' weights, :mod:`pbdqp.control.agreement`); decision : DecisionSpace; weights : the
    controller's StepWeights, or None for your own tasks; problem : StepProblem; runner : Solver;
    solver : its name; constraints : sequence; slack : None or the slack weight; cache : list (T,)
    of the whole steps' targets, shared by the engines of one pose
    """

    name = "python"

    def __init__(self, robot, tg, tc, decision, weights, problem, runner, solver, constraints, slack, cache):
        self.robot, self.tg, self.tc, self.decision, self.weights = robot, tg, tc, decision, weights
        self.step_problem, self.runner, self.solver, self.constraints, self.slack = problem, runner, solver, constraints, slack
        self.cache = cache
        self.posture = np.empty(robot.n_joints)

    def targets_at(self, tau):
        """(ξ̂^θ, ξ̂^x, ξ̂^y, W^θ, W^x, W^y) at the fractional step tau, then the step weights
        (P_const, WM_θ, W^x, W_hand, A^zᵀW^y) when the tasks are eq. 13's; linearly interpolated
        between whole steps (the weights are linear in W), kept for whole steps."""
        k = int(tau + 1e-12)
        cache = self.cache
        if tau - k < 1e-12 and cache[k] is not None:
            return cache[k]
        tg, w = self.tg, self.weights
        arrays = [tg.xi_hat["theta"], tg.xi_hat["x"], tg.xi_hat["y"], tg.W["theta"], tg.W["x"], tg.W["y"]]
        if w is not None:
            arrays += [w.P_const, w.WM_theta, w.W_x, w.W_hand, w.AzW_y, w.xi_hat["theta"], w.xi_hat["x"], w.xi_hat["y"]]
        a = tau - k
        if a < 1e-12 or k + 1 >= len(cache):
            k = min(k, len(cache) - 1)
            cache[k] = tuple(arr[k] for arr in arrays)
            return cache[k]
        return tuple((1 - a) * arr[k] + a * arr[k + 1] for arr in arrays)

    def problem(self, origins, odot, tau_now, advance, dt, velocity, lag, pace, wait) -> tuple:
        """(state, qp, H, x, tau) of the step from the posture in :attr:`posture` at the fractional
        step tau_now to the phase tau it lets the skill go to (at most ``advance`` steps further:
        :func:`pbdqp.control.phase.next_phase`): its :class:`pbdqp.qp.state.StepState` (the
        controller's targets, the tasks' weights), the ``qpsolvers.Problem`` ½uᵀPu + qᵀu s.t.
        G u ≤ h, A u = b in the step unknown u (θ_next = θ + S u) exactly as the step solves it (its
        ``constraint_rows`` and ``equality_rows`` name the rows), H of eq. 12 at the posture, the
        hands x there and tau. Tasks of one's own are built at whole steps: their phase moves by
        whole steps (it holds while the rate is below one half)."""
        th = finite_array("theta_measured", self.posture, ndim=1)
        tg, robot = self.tg, self.robot
        x, J_tilde = robot.hands_and_jacobian_unchecked(th)
        xi = tg.latent(th, x, origins)
        now = self.targets_at(tau_now)
        H = float(quadratic_cost((xi["theta"] - now[0], xi["x"] - now[1], xi["y"] - now[2]), now[3:6]))
        last = len(self.cache) - 1
        tau = next_phase(pace, x, tg.y(x, origins), tau_now, advance, last, wait, lag)
        if self.weights is None and pace[0] >= 0 and abs(tau - round(tau)) >= 1e-12:
            whole = int(round(tau_now))  # own tasks: a whole step, or the same one again
            tau = float(min(whole + 1, last)) if tau - tau_now >= 0.5 * advance else float(whole)
        j = int(round(tau))
        state = StepState(j, th, x, J_tilde, self.decision, xi, self.tc, robot, dt, odot, velocity, lag)
        if self.weights is not None:
            nxt = self.targets_at(tau)
            aim = nxt[11:14]  # the ξ̂ the step tracks (the controller's)
            c4 = aim[2] - xi["y"] + odot @ tg.A["y"]
            P, b = normal_equations(*nxt[6:11], self.weights.hand_map(J_tilde), aim[0] - xi["theta"], aim[1] - xi["x"], c4,
                                    self.weights.homing, self.weights.theta_mean - th)
            G = h = Aeq = beq = None
            rows, eq_rows, owners = [], [], []
            if self.constraints:
                G, h, rows = self.step_problem.inequalities(state, owners)
                Aeq, beq, eq_rows = self.step_problem.equalities(state)
            qp = step_qp(P, b, G, h, Aeq, beq)
            qp.constraint_rows, qp.constraint_owners, qp.equality_rows = rows, owners, eq_rows
        else:
            if abs(tau - j) >= 1e-12:
                raise ValueError("a dt between skill steps needs the tasks of eq. 13 (tasks=None)")
            qp = self.step_problem.qp(state)
        return state, qp, H, x, tau

    def __call__(self, origins, odot, tau_now, advance, dt, velocity, lag, pace, wait) -> Tick:
        state, qp, H, x, tau = self.problem(origins, odot, tau_now, advance, dt, velocity, lag, pace, wait)
        th, S, j, T = state.theta, self.decision.S, state.j, len(self.cache)
        if self.weights is not None and self.solver == "analytic":
            try:
                u = cholesky_solve(0.5 * qp.P, -0.5 * qp.q)
            except NotPositiveDefiniteError as exc:
                raise InfeasibleStepError(f"step {j} of {T - 1}: {exc}") from None
            return Tick(th + S @ u, H, x, 1, 0.0, 0, [], "solved", 0.0, tau)
        slacked = self.slack is not None and qp.G is not None
        plain = qp
        if slacked:
            qp = with_slack(qp, self.slack)
        n_u = S.shape[1]
        try:
            sol = self._solve(qp, j, T)
        except InfeasibleStepError as exc:
            note = self.step_problem.weight_note(state) if self.weights is None else None
            if note is None:
                raise
            raise InfeasibleStepError(f"{exc}; {note}") from None
        if plain.G is not None:
            sol = self._pushed_and_corrected(plain, sol, th, S, j, T, slacked)
        violation = float(np.max(sol.u[n_u:], initial=0.0)) if slacked else 0.0
        return Tick(th + S @ sol.u[:n_u], H, x, sol.iterations, sol.solve_time, len(sol.active), sol.active, sol.status,
                    violation, tau)

    def _solve(self, qp, j: int, T: int):
        """The backend's solution of one step's QP; a failure as an InfeasibleStepError naming the step and the constraints."""
        try:
            return self.runner.solve(qp)
        except SolverError as exc:
            raise InfeasibleStepError(f"step {j} of {T - 1}: {exc}; constraints: {constraint_names(self.constraints)}") from None

    def _pushed_and_corrected(self, plain, sol, th, S, j: int, T: int, slacked: bool):
        """The step's solution after the sliding step's pushes (constraints with ``slide``:
        :meth:`pbdqp.qp.Constraint.pushes`) and the distance rows' arc corrections
        (:meth:`pbdqp.qp.Constraint.arc_corrected`, up to ``CORRECTIONS`` times), each followed by
        the QP again, as the compiled rollout does them; a QP that then finds no step leaves the
        step as it was."""
        n_u = S.shape[1]
        P, b = 0.5 * plain.P, -0.5 * plain.q  # ½uᵀPu − bᵀu (new arrays: the problem's own are kept)
        h = plain.h.copy()

        def again():
            problem = step_qp(P, b, plain.G, h, plain.A, plain.b)
            problem.constraint_rows, problem.equality_rows = plain.constraint_rows, plain.equality_rows
            try:
                found = self._solve(with_slack(problem, self.slack) if slacked else problem, j, T)
            except InfeasibleStepError:
                return sol  # no step keeps the rows: the step as it was
            found.iterations += sol.iterations
            found.solve_time += sol.solve_time
            return found

        sliding = [c for c in self.constraints if c.slide]
        if sliding:
            try:
                u_star = cholesky_solve(P, b)
            except NotPositiveDefiniteError:  # your own tasks may leave directions free: no unconstrained step, no push
                u_star = None
            if u_star is not None and sum(c.pushes(th, S, u_star, sol.u[:n_u], P, b) for c in sliding):
                sol = again()
        rows = [(c, start, stop) for c, (_, start, stop) in zip(plain.constraint_owners, plain.constraint_rows)]
        for _ in range(CORRECTIONS):
            if not sum(c.arc_corrected(th, S, sol.u[:n_u], plain.G[start:stop], h[start:stop]) for c, start, stop in rows):
                break
            sol = again()  # (as it was when the QP finds no step: the next round tightens further, as the compiled step)
        return sol

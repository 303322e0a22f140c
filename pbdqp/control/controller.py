"""The greedy controller of VI-C as a feedback law: one step per tick from the measured posture.

Each step starts from where the robot *is*: :meth:`Controller.step` takes the measured θ (and, if it
moved, where the object is now), builds that step's problem (the tasks of eq. 13, or your own, and
the constraints) and returns the next joint command. :func:`pbdqp.reproduce` on its Python path is
this controller fed its own commands; its compiled path is the same step in the rollout kernel,
tested equal to it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np
import qpsolvers
from numpy.typing import ArrayLike

from ..errors import InfeasibleStepError, NotPositiveDefiniteError, SolverError
from ..qp.lagrange import cholesky_solve, normal_equations, step_weights
from ..qp.problem import StepProblem
from ..qp.slack import with_slack
from ..qp.solvers import Solver
from ..qp.space import decision_space
from ..qp.state import StepState
from ..qp.tasks import controller_tasks
from ..util.checks import finite_array
from ..learning.frames import OBJECT
from . import kernels
from .context import context, frame_velocity, object_vector
from .metric import MAX_PRECISION, quadratic_cost, targets

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..learning.model import Skill


def start_posture(skill, robot, theta0, space, constraints=()):
    """θ at t_0: the generalised θ̂_0 by default (clipped into any JointLimits among ``constraints``,
    since the generalised posture may sit just outside a limit the demonstrations touched); a given
    θ0 is used as is, and in the latent space it is projected on the latent subspace."""
    tg = targets(skill)
    A, mean = tg.A["theta"], tg.mean["theta"]
    if theta0 is None:
        theta = A @ tg.xi_hat["theta"][0] + mean
        for c in constraints:
            box = c.posture_bounds(robot)
            if box is not None:
                theta = np.clip(theta, *box)
        return theta
    theta0 = finite_array("theta0", theta0, ndim=1)
    if theta0.shape != (robot.n_joints,):
        raise ValueError(f"theta0 must have {robot.n_joints} values, got {theta0.shape}")
    if space == "latent":
        return A @ (A.T @ (theta0 - mean)) + mean
    return theta0


def resolve_solver(solver: str, constraints) -> str:
    """The backend a controller uses: ``"auto"`` is the paper's ``"analytic"`` step without
    constraints and the dual active-set QP (``"active_set"``, compiled) with them; any other name
    is taken as it is. A constrained analytic step is refused."""
    if solver == "auto":
        return "active_set" if constraints and kernels.available() else ("daqp" if constraints else "analytic")
    if solver == "analytic" and constraints:
        raise ValueError("the analytic solver handles no constraints; choose a QP solver ('active_set', 'daqp', ...) or 'auto'")
    return solver


def compiled_rows(skill, robot, solver, constraints, n_u, tasks=None, engine="auto", slack=None, fallback=None,
                  settings=None):
    """The constraints as the compiled kernel's arrays (:func:`kernels.constraint_arrays`) when a
    step can run compiled — the "analytic" or "active_set" solver, the tasks of eq. 13, engine
    "auto", no slack, fallback or settings, numba importable, constraints that compile — else None."""
    if tasks is None and solver in ("analytic", "active_set") and engine == "auto" and slack is None \
            and fallback is None and not settings and kernels.available():
        return kernels.constraint_arrays(constraints, robot, n_u, np.diff(skill.t))
    return None


class Controller:
    """The step controller of VI-C, called once per tick.

    Parameters
    ----------
    skill, robot, solver, space, constraints, tasks, damping, fallback, max_precision, slack,
    settings : as :func:`pbdqp.reproduce`
    engine : "auto" runs each step in the compiled rollout kernel (:class:`pbdqp.control.kernels.CompiledStep`,
        the code of reproduce's compiled path) where reproduce would; "python" steps in Python with
        pinocchio's kinematics (every other case)

    Attributes
    ----------
    j : float, the skill step the controller is at (an integer unless ``step`` was given a dt)
    done : bool, whether the skill's last step has been reached
    H : float, eq. 12 at the last measured state (against the targets of its step)
    status : str, the solver's status of the last step
    engine : "numba" (the compiled tick) or "python", the engine the steps run on
    o : (3 n_hands,) metres, the object's point for each hand now
    frames : dict name → (4, 4), the task frames' poses now ({} for the paper's skill)

    Examples
    --------
    >>> controller = Controller(skill, robot, space="joint", constraints=[JointLimits(robot)])
    >>> command = controller.reset(object_position)
    >>> while not controller.done:
    ...     command = controller.step(read_joint_encoders(), object_position=track_object())
    """

    def __init__(self, skill: Skill, robot: Robot, solver: str = "auto", space: str = "latent", constraints: Sequence = (),
                 tasks: Sequence | None = None, damping: float = 1e4, fallback: str | None = None,
                 max_precision: float = MAX_PRECISION, slack: float | None = None, settings: dict | None = None,
                 engine: str = "auto") -> None:
        skill.check_robot(robot)
        if engine not in ("auto", "python"):
            raise ValueError(f"engine must be 'auto' or 'python', got {engine!r}")
        self.skill, self.robot = skill, robot
        self.constraints = list(constraints)
        self.solver = resolve_solver(solver, self.constraints)
        self.space, self.damping = space, damping
        self.tasks = None if tasks is None else list(tasks)
        self.runner = Solver(self.solver, fallback=fallback, settings=settings)
        self.slack = slack
        self._unposed = targets(skill, max_precision)
        self._rows = compiled_rows(skill, robot, self.solver, self.constraints, decision_space(self._unposed, space, damping).n_u,
                                   tasks, engine, slack, fallback, settings)
        self.engine = "numba" if self._rows is not None else "python"
        self._poses = {}
        self._pose(self._unposed.rotations)
        self.j, self.o, self.origins, self.odot, self.frames = 0.0, None, None, None, {}
        self._last, self._step_dt = skill.T - 1, float(skill.t[1] - skill.t[0])
        self.H, self.status = float("nan"), "not started"
        self._log = {k: [] for k in ("iterations", "solve_time", "n_active", "status", "active", "violation", "H")}

    def _pose(self, rotations) -> None:
        """Pose the targets in the frames' rotations (P, 3, 3) and make what a step needs from them
        (decision space, step weights, the problem, the compiled step), once per rotations."""
        key = np.asarray(rotations, float).tobytes()
        if key not in self._poses:
            tg = self._unposed.posed(rotations)
            decision = decision_space(tg, self.space, self.damping)
            weights = step_weights(tg, decision) if self.tasks is None else None
            problem = StepProblem(controller_tasks(decision) if self.tasks is None else self.tasks, self.constraints)
            kernel = None if self._rows is None else kernels.CompiledStep(tg, weights, self.robot.tree, self._rows)
            # the targets of whole steps, made once per pose, decision space and tasks and kept with the targets
            store = tg.__dict__.setdefault("_controller_steps", {})
            cache = store.setdefault((decision.name, decision.damping, self.tasks is None), [None] * self.skill.T)
            self._poses[key] = (tg, decision, weights, problem, kernel, cache)
        self.tg, self.decision, self.weights, self.problem, self._kernel, self._cache = self._poses[key]

    @property
    def T(self) -> int:
        """Number of steps of the skill."""
        return self.skill.T

    @property
    def done(self) -> bool:
        return self.j >= self._last

    def reset(self, object_position: ArrayLike | None = None, theta0: ArrayLike | None = None,
              object_velocity: ArrayLike | None = None, frames: dict | None = None) -> np.ndarray:
        """Start at step 0: returns the start posture (``theta0``, or the generalised θ̂_0 clipped
        into the joint limits), the first command.

        object_position : (3,) or (3 n_hands,) metres (None when ``frames`` gives the object's pose);
        object_velocity : ȯ in metres per step, used while :meth:`step` is given no new object
        position (default 0, as in the paper); frames : dict name → (4, 4) world ← frame, the task
        frames' poses of a task-parameterized skill (see :func:`pbdqp.reproduce`).
        """
        ctx = context(self.skill, self.robot.n_hands, object_position, frames)
        self._set_context(ctx)
        self.odot = frame_velocity(object_velocity, ctx, self.robot.n_hands)
        self.j = 0.0
        for values in self._log.values():
            values.clear()
        self.status = "reset"
        return start_posture(self.skill, self.robot, theta0, self.space, self.constraints)

    def step(self, theta_measured: ArrayLike, object_position: ArrayLike | None = None, dt: float | None = None,
             frames: dict | None = None) -> np.ndarray:
        """The next joint command (n_joints,) from the measured posture.

        Parameters
        ----------
        theta_measured : (n_joints,) radians, where the robot is now
        object_position : where the object is now ((3,) or (3 n_hands,), metres); its change since
            the last tick is the object velocity ȯ of this step (eq. 1's y = x − o follows it)
        frames : dict name → (4, 4), the frames that moved (the others keep their last pose); a
            frame's translation moves its origin like the object's, a new rotation re-poses the targets
        dt : seconds to advance; default one step of the skill. A dt that is not a whole number of
            skill steps takes the targets and weights interpolated between the steps around it.

        Raises
        ------
        InfeasibleStepError
            The step's constraints cannot be met (the message names the step and the constraints).
        """
        if self.o is None:
            raise ValueError("call reset(object_position) before step()")
        if self.j >= self._last:
            raise ValueError(f"the skill is done (step {self._last} of {self._last} reached); call reset() to start again")
        kernel = self._kernel
        th = kernel.th if kernel is not None else np.empty(self.robot.n_joints)
        try:
            th[:] = theta_measured
            shaped = np.shape(theta_measured) == th.shape
        except (ValueError, TypeError):
            shaped = False
        if not shaped:
            raise ValueError(f"theta_measured must have {self.robot.n_joints} values, got shape {np.shape(theta_measured)}")
        odot = self.odot
        if object_position is not None or frames is not None:
            before = self.origins
            self._set_context(self._moved(object_position, frames))
            odot = self.origins - before
        advance = 1.0 if dt is None else float(dt) / self._step_dt
        if not advance > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        target = min(self.j + advance, float(self._last))
        seconds = self._step_dt * (target - self.j)
        if self._kernel is not kernel:  # the context re-posed the targets: the posture goes to the new step
            kernel = self._kernel
            kernel.th[:] = th
            th = kernel.th
        if kernel is not None:
            try:
                out = kernel(self.origins, odot, self.j, target, seconds)
            except (NotPositiveDefiniteError, InfeasibleStepError) as exc:
                names = ", ".join(c.name for c in self.constraints) or "no constraints"
                raise InfeasibleStepError(f"{exc}; constraints: {names}") from None
            if out is None:
                finite_array("theta_measured", th, ndim=1)  # names the value that is not finite
            command, self.H, iterations, n_active = out
            self._record(iterations, 0.0, n_active, [], "solved", 0.0)
        else:
            finite_array("theta_measured", th, ndim=1)
            command = th + self.decision.S @ self._solve(th, self.j, target, odot, seconds)
        self.j = target
        return command

    def _set_context(self, ctx) -> None:
        self._pose(ctx.rotations[0])
        self.o, self.origins, self.frames = ctx.o[0], ctx.origins[0], ctx.one()

    def _moved(self, object_position, frames):
        """The context after the object moved to ``object_position`` and ``frames`` moved: an object
        that only translates keeps its rotation."""
        poses = dict(self.frames)
        poses.update(frames or {})
        if object_position is not None and self.skill.frames is not None and OBJECT not in (frames or {}):
            o = object_vector(object_position, self.robot.n_hands)
            T = np.array(poses[OBJECT], dtype=float)
            T[:3, 3] = o[:3] - T[:3, :3] @ self.skill.object_offsets[0]
            poses[OBJECT] = T
        return context(self.skill, self.robot.n_hands, object_position, poses or None)

    # ---------------------------------------------------------------- one step
    def _targets(self, tau):
        """(ξ̂^θ, ξ̂^x, ξ̂^y, W^θ, W^x, W^y) at the fractional step tau, then the step weights
        (P_const, WM_θ, W^x, W_hand, A^zᵀW^y) when the tasks are eq. 13's; linearly interpolated
        between whole steps (the weights are linear in W), kept for whole steps."""
        k = int(tau + 1e-12)
        if tau - k < 1e-12 and self._cache[k] is not None:
            return self._cache[k]
        tg, w = self.tg, self.weights
        arrays = [tg.xi_hat["theta"], tg.xi_hat["x"], tg.xi_hat["y"], tg.W["theta"], tg.W["x"], tg.W["y"]]
        if w is not None:
            arrays += [w.P_const, w.WM_theta, w.W_x, w.W_hand, w.AzW_y]
        a = tau - k
        if a < 1e-12 or k + 1 >= len(self._cache):
            k = min(k, len(self._cache) - 1)
            self._cache[k] = tuple(arr[k] for arr in arrays)
            return self._cache[k]
        return tuple((1 - a) * arr[k] + a * arr[k + 1] for arr in arrays)

    def _solve(self, th, tau_now, tau, odot, dt):
        tg, robot, S = self.tg, self.robot, self.decision.S
        x, J_tilde = robot.hands_and_jacobian_unchecked(th)
        xi = tg.latent(th, x, self.origins)
        now = self._targets(tau_now)
        self.H = float(quadratic_cost((xi["theta"] - now[0], xi["x"] - now[1], xi["y"] - now[2]), now[3:6]))
        j = int(round(tau))
        whole = abs(tau - j) < 1e-12
        state = None
        if self.weights is not None:
            nxt = self._targets(tau)
            c4 = nxt[2] - xi["y"] + odot @ tg.A["y"]
            P, b = normal_equations(*nxt[6:], self.weights.hand_map(J_tilde), nxt[0] - xi["theta"], nxt[1] - xi["x"], c4)
            if self.solver == "analytic":
                try:
                    u = cholesky_solve(P, b)
                except NotPositiveDefiniteError as exc:
                    raise InfeasibleStepError(f"step {j} of {self.T - 1}: {exc}") from None
                self._record(1, 0.0, 0, [], "solved", 0.0)
                return u
            G = h = Aeq = beq = None
            rows = eq_rows = []
            if self.constraints:
                state = StepState(j, th, x, J_tilde, self.decision, xi, tg, robot, dt, odot)
                G, h, rows = self.problem.inequalities(state)
                Aeq, beq, eq_rows = self.problem.equalities(state)
            qp = qpsolvers.Problem(2.0 * P, -2.0 * b, G, h, Aeq, beq)
            qp.constraint_rows, qp.equality_rows = rows, eq_rows
        else:
            if not whole:
                raise ValueError("a dt between skill steps needs the tasks of eq. 13 (tasks=None)")
            qp = self.problem.qp(StepState(j, th, x, J_tilde, self.decision, xi, tg, robot, dt, odot))
        slacked = self.slack is not None and qp.G is not None
        if slacked:
            qp = with_slack(qp, self.slack)
        try:
            sol = self.runner.solve(qp)
        except SolverError as exc:
            names = ", ".join(c.name for c in self.constraints) or "no constraints"
            raise InfeasibleStepError(f"step {j} of {self.T - 1}: {exc}; constraints: {names}") from None
        n_u = S.shape[1]
        violation = float(np.max(sol.u[n_u:], initial=0.0)) if slacked else 0.0
        self._record(sol.iterations, sol.solve_time, len(sol.active), sol.active, sol.status, violation)
        return sol.u[:n_u]

    def _record(self, iterations, solve_time, n_active, active, status, violation):
        self.status = status
        log = self._log
        log["iterations"].append(iterations)
        log["solve_time"].append(solve_time)
        log["n_active"].append(n_active)
        log["status"].append(status)
        log["active"].append(list(active))
        log["violation"].append(violation)
        log["H"].append(self.H)

    def stats(self) -> dict:
        """Per-step records since :meth:`reset`: "iterations", "solve_time" (s), "n_active",
        "violation" (slack mode) and "H" (eq. 12 at each measured state) as arrays, "status" and
        "active" as lists (the compiled engine counts the active rows, it does not name them)."""
        out = {k: np.array(v) for k, v in self._log.items() if k not in ("status", "active")}
        out["iterations"] = out["iterations"].astype(int)
        out["n_active"] = out["n_active"].astype(int)
        out["status"], out["active"] = list(self._log["status"]), [list(a) for a in self._log["active"]]
        return out

"""Batched rollout: many contexts (object positions) advanced together, one vectorised step at a time.

Every quantity that depends only on t is computed once per skill (W's, ξ̂'s, the merged hand weight
W^x + A^zᵀ W^y A^z); each step then needs one batched forward-kinematics pass, a few batched
matrix products and a batched Cholesky solve. Contexts where a hard constraint would be violated
are re-solved one by one with a dense QP, so results equal :func:`pbdqp.reproduce` context by context.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence
import warnings

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DivergenceWarning, ExtrapolationWarning, InfeasibleStepError, NotPositiveDefiniteError, SolverError
from ..kinematics import batch as batch_kinematics
from ..qp.collisions import Collisions
from ..qp.compiled_step import compiled_extras
from ..qp.lagrange import cholesky_solve
from ..qp.problem import StepProblem
from ..qp.solvers import Solver
from ..qp.space import decision_space, homing_of
from ..qp.state import StepState
from ..qp.tasks import controller_tasks
from ..util.checks import instances
from tqdm.auto import tqdm

from . import blocking, kernels
from .context import contexts, frame_views
from .metric import MAX_PRECISION, step_costs
from .outcome import describe, extrapolation, judge
from .prepared import DEFAULT_SPACE, constraint_rows, given_start, motion_constraints, resolve_solver, start_posture
from .controller import Controller
from .kernels.phase import lag_ratio
from .phase import MAX_DURATION, at_phases, clock_times, max_steps, on_clock, summary
from .plan import planned, skill_plan
from .reproduction import Motion

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..learning.model import Skill


@dataclass(eq=False)
class BatchReproduction(Motion):
    """Reproductions of B contexts: the fields of :class:`Reproduction` with a leading batch axis.

    theta (B, N, n_joints), x (B, N, 3 n_hands), y (B, N, 3 n_hands · P), H (B, N), object_positions
    (B, 3 n_hands), frames name → (B, 4, 4) ({} for the paper's skill); h and h_proba (B, N, n_hands)
    at each posture's phase; t (N,) seconds on the clock; phase (B, N) each posture's skill step,
    ``finished`` (B,) and ``delay`` (B,) seconds (:mod:`pbdqp.control.phase`: N = T when no context
    was held back; a context that ended earlier than the longest holds its last posture, phase T − 1);
    ``n_constrained`` (N − 1,) counts the contexts with an active constraint at each step (re-solved
    as a QP on the numpy engine; with an active row of the compiled QP on the numba engine);
    ``blocked`` (B,) None, or the obstacle that stopped the context (:attr:`Reproduction.blocked`).
    The outcome of each context, as :class:`Reproduction`'s: ``extrapolation`` (B,) list of dicts (None:
    no demonstrations kept), ``reached`` (B,) bool, ``final_error`` {"relations": names, "error" (B, R)
    metres, "tolerance" (R,) metres}, ``moments`` {"relations", "kinds", "steps", "times" (M,) s,
    "error" (B, M) m, "tolerance" (M,) m, "met" (B, M)}, ``diverged`` (B,) list of None or the reason.
    """

    object_positions: np.ndarray
    solver: str
    space: str
    n_constrained: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    frames: dict = field(default_factory=dict)
    extrapolation: list | None = None
    reached: np.ndarray | None = None
    final_error: dict = field(default_factory=dict)
    diverged: list = field(default_factory=list)
    moments: dict = field(default_factory=dict)
    phase: np.ndarray | None = None
    finished: np.ndarray | None = None
    delay: np.ndarray | None = None
    blocked: list = field(default_factory=list)

    @property
    def extrapolated(self) -> np.ndarray | None:
        """(B,) whether each context lies outside the demonstrated ones (None: no demonstrations kept)."""
        return None if self.extrapolation is None else np.array([bool(e) for e in self.extrapolation])

    @property
    def H_mean(self) -> np.ndarray:
        """(B,) mean H per context."""
        return self.H.mean(axis=1)


def reproduce_batch(skill: Skill, robot: Robot, object_positions: ArrayLike | None, solver: str = "auto",
                    space: str = DEFAULT_SPACE, constraints: Sequence = (), theta0: ArrayLike | None = None,
                    damping: float = 1e4, max_precision: float = MAX_PRECISION, progress: bool = False,
                    engine: str = "auto", settings: dict | None = None, frames: dict | None = None,
                    limits: bool = True, extra_tasks: Sequence = (), phase: bool = True,
                    max_duration: float = MAX_DURATION, homing: float | None = None) -> BatchReproduction:
    """:func:`pbdqp.reproduce` for B object positions at once.

    Parameters
    ----------
    object_positions : (B, 3) one point per context for every hand, or (B, 3 n_hands), metres
        (None when ``frames`` gives the object's poses)
    solver : the QP backend for the contexts where a constraint is active ("analytic" refuses
        constraints, as in :func:`reproduce`)
    limits : as :func:`reproduce` (default True: the robot's joint, velocity and acceleration limits)
    constraints : the same constraints as :func:`reproduce`; each step is first solved without them
        for the whole batch, and only the contexts whose unconstrained step violates one are re-solved
        with the QP backend (the QP's optimum is the unconstrained one whenever that is feasible)
    progress : show a tqdm progress bar over the steps (numpy engine)
    settings : mapping of backend settings for ``solver`` (see :class:`pbdqp.qp.Solver`)
    engine : "numba" (the compiled kernel of :mod:`pbdqp.control.kernels`, contexts spread over the
        CPU cores: the analytic step, or the compiled dual active-set QP with the built-in
        constraints), "numpy" (vectorised over the batch, one step at a time; contexts with an
        active constraint re-solved with ``solver``), or "auto" (numba when it applies and imports,
        else numpy). The first numba call of a Python installation compiles the kernel (about 20 s)
        and caches it.
    frames : dict name → (B, 4, 4), the task frames' poses per context (see :func:`reproduce`).
        Contexts whose frames turn alike run together; each distinct set of rotations poses the
        targets once.
    extra_tasks : tasks added to the controller's own, as in :func:`reproduce`: frame tasks
        (:class:`pbdqp.qp.FrameTask`, :class:`pbdqp.qp.RelativeFrameTask`: their targets read at the call) and those of constant form
        (:meth:`pbdqp.qp.Task.constant_form`: a posture task, a joint coupling, a velocity damping)
        run in the compiled rollout with eq. 13's (:func:`pbdqp.qp.compiled_step.compiled_extras`);
        with any other (a task of one's own) the contexts run one after the other on
        the Python step of a :class:`pbdqp.Controller` (a UserWarning says so)
    phase, max_duration : as :func:`reproduce`, per context (the compiled kernel paces every context
        itself; the numpy engine rolls out on the clock and runs again, on a :class:`pbdqp.Controller`,
        each context whose hands lagged beyond their tolerances: the others are their paced rollout)

    Returns
    -------
    BatchReproduction
    """
    skill.check_robot(robot)
    constraints = motion_constraints(robot, constraints, limits)
    solver = resolve_solver(solver, constraints)
    if engine not in ("auto", "numba", "numpy"):
        raise ValueError(f"engine must be 'auto', 'numba' or 'numpy', got {engine!r}")
    qp_solver = Solver(solver, settings=settings)  # also checks the settings when no constraint needs it
    sp = skill_plan(skill, robot.hand_names, max_precision)  # what is derived from the skill, once
    unposed = sp.tg
    extra_tasks = instances("extra_tasks", extra_tasks)
    # extra frame tasks and tasks of constant form (posture, coupling, velocity damping) join eq. 13's in the compiled rollout
    extras = compiled_extras(extra_tasks, robot, decision_space(unposed, space, damping)) if extra_tasks else None
    compiled_rows = None
    if solver in ("analytic", "active_set") and not settings and kernels.available() and engine in ("auto", "numba") \
            and (not extra_tasks or extras is not None):
        compiled_rows = constraint_rows(constraints, robot, decision_space(unposed, space, damping).n_u, skill.t)
    if extra_tasks and compiled_rows is None:
        if engine == "numba":
            raise ValueError("the numba engine holds eq. 13's tasks and extra frame tasks and tasks of constant form (posture, "
                             "coupling, velocity damping) only: these extra_tasks run on the Python step (engine='auto')")
        warnings.warn("extra_tasks: the contexts run one after the other on the Python step (the compiled rollout holds "
                      "eq. 13's tasks and extra frame tasks and tasks of constant form)", UserWarning, stacklevel=2)
    if engine == "numba" and compiled_rows is None:
        raise ValueError("the numba engine runs the analytic and active_set solvers with the built-in constraints "
                         "(JointLimits, VelocityLimits, HalfSpace, LinearInequality), and needs numba installed")
    ctx = contexts(skill, robot.n_hands, object_positions, frames)
    for k, o in enumerate(ctx.o):
        mistake = robot.unit_mistake(o)
        if mistake:
            raise ValueError(f"object_positions[{k}]: {mistake}")
    theta0 = given_start(robot, theta0)  # its shape said before anything is computed from it
    outside = extrapolation(sp.boxes, ctx.o, ctx.frames, theta0, robot.joint_names, robot.hand_names)
    if outside and any(outside):
        worst = max(range(ctx.B), key=lambda b: max((e["times"] for e in outside[b].values()), default=0.0))
        warnings.warn(f"extrapolating: {sum(map(bool, outside))} of {ctx.B} contexts lie outside the demonstrated ones; "
                      f"the farthest, context {worst}: {describe(outside[worst])}", ExtrapolationWarning, stacklevel=2)
    B, T = ctx.B, skill.T
    start = start_posture(sp.start, robot, theta0, constraints)
    homing = homing_of(constraints, homing)
    n_steps = max_steps(T, max_duration if phase else None)
    runs = [None] * B  # per context: (θ (N_b, n), x, H, phase (N_b,))
    n_constrained = np.zeros(n_steps, int)
    options = dict(solver=solver, space=space, constraints=constraints, extra_tasks=extra_tasks, damping=damping, homing=homing,
                   max_precision=max_precision, settings=settings, limits=False, phase=phase, max_duration=max_duration)
    keys = [R.tobytes() for R in ctx.rotations]
    for key in dict.fromkeys(keys):  # the contexts whose frames turn alike, in order of appearance
        group = np.array([b for b, k in enumerate(keys) if k == key])
        plan = planned(sp, robot, ctx.rotations[group[0]], space, damping, phase, max_duration, homing)
        tg, tc, decision, weights, paced = plan.tg, plan.tc, plan.decision, plan.weights, plan.pace  # H's targets, the controller's
        O = ctx.origins[group]
        if compiled_rows is not None:
            names = ", ".join(c.name for c in constraints) or "no constraints"
            try:
                th, x, _, cost, n_active, _, phases, lengths = kernels.rollout_contexts(
                    tg, weights, robot.tree, start, O, constraints=compiled_rows, index=group, pace=paced, n_steps=n_steps,
                    arrays=plan.kernel_arrays if extras is None else kernels.with_extra_tasks(plan.kernel_arrays, extras))
            except (NotPositiveDefiniteError, InfeasibleStepError) as exc:
                raise InfeasibleStepError(f"{exc}; constraints: {names}") from None
            n_constrained += (n_active > 0).sum(axis=0)
            for i, b in enumerate(group):
                N = int(lengths[i])
                runs[b] = (th[i, :N], x[i, :N], cost[i, :N], phases[i, :N])
            continue
        if extra_tasks:
            lagged = list(range(len(group)))
        else:
            th, x, cost = _numpy_rollout(skill, robot, tg, tc, decision, weights, start, O, constraints, qp_solver,
                                         n_constrained[:T - 1], progress, group)
            lagged = [i for i in range(len(group)) if phase and _lags(paced, x[i], tg.y(x[i], O[i]), T)]
            for i, b in enumerate(group):
                runs[b] = (th[i], x[i], cost[i], np.arange(T, dtype=float))
        for i in lagged:  # on the Python step of a Controller, paced
            b = int(group[i])
            th_b, ph_b = _controller_rollout(skill, robot, ctx, b, start, options, n_constrained)
            x_b = batch_kinematics.forward(robot.tree, th_b)[0]
            runs[b] = (th_b, x_b, step_costs(tg.at(ph_b), th_b, x_b, tg.y(x_b, O[i])), ph_b)
    N = max(len(r[3]) for r in runs)
    theta, X, H, phases = (_held(runs, k, N) for k in range(4))
    Y = frame_views(X, ctx)
    clock = all(on_clock(r[3], T) for r in runs)
    if clock:
        reached, final, found, diverged = judge(sp.judgement, X, Y, ctx.o)
    else:  # each context at its own phases
        reached, final, found, diverged = _judge_each(sp, X, Y, ctx.o, runs)
    if any(diverged):
        first = next(b for b, d in enumerate(diverged) if d)
        warnings.warn(f"diverged: {sum(map(bool, diverged))} of {B} contexts; context {first}: {diverged[first]}",
                      DivergenceWarning, stacklevel=2)
    t = sp.t.copy() if clock else clock_times(sp.t, max((r[3] for r in runs), key=len))
    done = [summary(clock_times(sp.t, r[3]), r[3], T, sp.t) for r in runs]
    return BatchReproduction(t, theta, X, Y, at_phases(sp.commands, phases), at_phases(sp.hands, phases), H, ctx.o,
                             solver, space, n_constrained[:N - 1], ctx.frames, outside, reached, final, diverged, found,
                             phase=phases, finished=np.array([d["finished"] for d in done]),
                             delay=np.array([d["delay"] for d in done]), blocked=_blocked_each(runs, found, reached, constraints, sp))


def _blocked_each(runs, found, reached, constraints, sp) -> list:
    """(B,) :func:`pbdqp.control.blocking.blocked` of each context that missed a moment (None for
    the others), from its own run: its postures, phases and moments."""
    out = [None] * len(runs)
    if not any(isinstance(c, Collisions) for c in constraints):
        return out
    for b in np.flatnonzero(~np.asarray(reached, bool)):
        th, _, _, ph = runs[b]
        moments = [{"met": bool(found["met"][b, k]), "step": int(found["steps"][k]), "kind": found["kinds"][k]}
                   for k in range(len(found["kinds"]))]
        out[b] = blocking.blocked(moments, th, clock_times(sp.t, ph), ph, constraints, sp.T)
    return out


def _held(runs, k: int, N: int) -> np.ndarray:
    """(B, N, ...) the k-th array (N_b, ...) of every run, each held at its last row up to N rows."""
    first = runs[0][k]
    out = np.empty((len(runs), N) + first.shape[1:], first.dtype)
    for b, r in enumerate(runs):
        values = r[k]
        out[b, :len(values)] = values
        out[b, len(values):] = values[-1]
    return out


def _lags(paced, x, y, T: int) -> bool:
    """Whether a clock-driven rollout's hands x (T, n_x), y (T, n_y) lag their aims beyond the
    tolerances at some step (where the phase would have slowed)."""
    _, aims, tolerances, columns = paced
    x, y = np.ascontiguousarray(x, float), np.ascontiguousarray(y, float)
    return any(lag_ratio(x[j], y[j], aims, tolerances, columns, j, 0.0) > 1.0 for j in range(T - 1))


def _judge_each(sp, X, Y, O, runs):
    """judge's batch outputs from each context judged at its own phases (against the skill plan
    ``sp``'s judgement): those on the clock in one call (their steps are the clock's), each other one alone."""
    B, T = len(runs), sp.T
    clock = [b for b, r in enumerate(runs) if on_clock(r[3], T)]
    on = set(clock)
    reached, reasons = np.zeros(B, bool), [None] * B
    final = found = None
    if clock:
        ok, final, found, why = judge(sp.judgement, X[clock, :T], Y[clock, :T], O[clock])
        final_error, moment_error, met = (np.empty((B,) + a.shape[1:], a.dtype) for a in (final["error"], found["error"], found["met"]))
        final_error[clock], moment_error[clock], met[clock], reached[clock] = final["error"], found["error"], found["met"], ok
        for b, reason in zip(clock, why):
            reasons[b] = reason
    for b, r in enumerate(runs):
        if b in on:
            continue
        ok, last, moments, reason = judge(sp.judgement, X[b, :len(r[3])], Y[b, :len(r[3])], O[b], steps=np.rint(r[3]).astype(int))
        if final is None:  # the relations and moments, from the first context judged
            names = list(last)
            final = {"relations": names, "tolerance": np.array([last[k]["tolerance"] for k in names])}
            found = {"relations": [d["relation"] for d in moments], "kinds": [d["kind"] for d in moments],
                     "steps": np.array([d["step"] for d in moments], int), "times": np.array([d["time"] for d in moments]),
                     "tolerance": np.array([d["tolerance"] for d in moments])}
            final_error, moment_error, met = np.empty((B, len(names))), np.empty((B, len(moments))), np.empty((B, len(moments)), bool)
        final_error[b] = [last[k]["error"] for k in final["relations"]]
        moment_error[b] = [d["error"] for d in moments]
        met[b] = [d["met"] for d in moments]
        reached[b], reasons[b] = ok, reason
    final = dict(final, error=final_error)
    found = dict(found, error=moment_error, met=met)
    return reached, final, found, reasons


def _controller_rollout(skill, robot, ctx, b, start, options, n_constrained) -> tuple:
    """(θ (N, n), phase (N,)) of context b of ``ctx`` by a :class:`pbdqp.Controller` built with
    ``options`` (the limits among its constraints already) fed its own commands from ``start``; the
    steps with an active constraint counted in n_constrained."""
    controller = Controller(skill, robot, **options)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)  # said once for the batch
        theta = [controller.reset(ctx.o[b], theta0=start, frames={k: v[b] for k, v in ctx.frames.items()} or None)]
        phases = [0.0]
        while not controller.done:
            theta.append(controller.step(theta[-1]))
            phases.append(controller.j)
    active = np.asarray(controller.stats()["n_active"]) > 0
    n_constrained[:len(active)] += active
    return np.array(theta), np.array(phases)


def _numpy_rollout(skill, robot, tg, tc, decision, weights, start, O, constraints, qp_solver, n_constrained, progress, index):
    """θ (B, T, n), x (B, T, 3h), H (B, T) of the contexts O (B, 3h·P), vectorised over the batch
    (the step from the controller's targets ``tc``, H from the skill's ``tg``)."""
    S = decision.S
    B, T, n = len(O), skill.T, robot.n_joints
    problem = StepProblem(controller_tasks(decision), constraints) if constraints else None
    theta = np.empty((B, T, n))
    X = np.empty((B, T, robot.n_x))
    theta[:, 0] = start
    steps = range(1, T)
    if progress:
        steps = tqdm(steps, desc=f"rolling out {B} contexts", unit="step")
    for j in steps:
        th = theta[:, j - 1]
        x, Jt = batch_kinematics.forward(robot.tree, th, jacobian=True)
        X[:, j - 1] = x
        xi = tg.latent(th, x, O)
        aim = weights.xi_hat  # the controller's ξ̂
        P, b = weights.normal_equations(j, weights.hand_map(Jt), aim["theta"][j] - xi["theta"],
                                        aim["x"][j] - xi["x"], aim["y"][j] - xi["y"], th)
        try:
            u = cholesky_solve(P, b)
        except NotPositiveDefiniteError as exc:
            raise InfeasibleStepError(f"step {j} of {T - 1}: {exc}") from None
        if constraints:
            velocity = (th - theta[:, j - 2]) / (skill.t[j - 1] - skill.t[j - 2]) if j >= 2 else np.zeros_like(th)
            u = _resolve_constrained(u, th, x, Jt, xi, O, j, decision, tc, robot, skill, problem, qp_solver, n_constrained,
                                     index, velocity)
        theta[:, j] = th + u @ S.T
    X[:, T - 1] = batch_kinematics.forward(robot.tree, theta[:, T - 1])[0]
    H = step_costs(tg, theta, X, tg.y(X, O[:, None, :]))
    return theta, X, H


def _resolve_constrained(u, th, x, Jt, xi, O, j, decision, tg, robot, skill, problem, solver, counter, index, velocity):
    """Re-solve, as a QP, the contexts whose unconstrained step violates a constraint; velocity
    (B, n_joints) rad/s is each context's previous step."""
    dt = float(skill.t[j] - skill.t[j - 1])
    zero = np.zeros(O.shape[1])
    for b in range(len(u)):
        state = StepState(j, th[b], x[b], Jt[b], decision, {k: v[b] for k, v in xi.items()}, tg, robot, dt, zero, velocity[b])
        G, h, _ = problem.inequalities(state)
        A, beq, _ = problem.equalities(state)
        feasible = (G is None or np.all(G @ u[b] <= h + 1e-12)) and (A is None or np.allclose(A @ u[b], beq))
        if feasible:
            continue
        counter[j - 1] += 1
        try:
            u[b] = solver.solve(problem.qp(state)).u
        except SolverError as exc:
            names = ", ".join(c.name for c in problem.constraints)
            raise InfeasibleStepError(f"context {int(index[b])}, step {j} of {skill.T - 1}: {exc}; constraints: {names}") from None
    return u

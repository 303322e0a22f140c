"""Reproduction of a skill for a new object position (paper VI-C, VII): the greedy step controller."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence
import warnings

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DivergenceWarning, ExtrapolationWarning, InfeasibleStepError, NotPositiveDefiniteError
from ..qp.compiled_step import compiled_extras
from ..qp.constraints import outside_sentence
from ..qp.space import homing_of
from ..util.checks import instances
from ..util.on_read import ComputedOnRead, OnRead
from . import blocking, kernels
from .context import context, frame_velocity, frame_views
from .controller import Controller
from .metric import MAX_PRECISION, step_costs
from .plan import rollout_plan, rows_state
from .prepared import DEFAULT_SPACE, compiled_rows, given_start, motion_constraints, resolve_solver
from .outcome import describe, extrapolation, judge, limited_steps, missed
from .phase import MAX_DURATION, at_phases, clock_times, on_clock, summary

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..learning.model import Skill


@dataclass(eq=False)
class Motion:
    """Fields shared by one reproduction and a batch of them (a batch adds a leading axis)."""

    t: np.ndarray
    theta: np.ndarray
    x: np.ndarray
    y: np.ndarray
    h: np.ndarray
    h_proba: np.ndarray
    H: np.ndarray = ComputedOnRead()


@dataclass(eq=False)
class Reproduction(Motion):
    """A reproduced motion.

    Attributes
    ----------
    t : (N,) seconds on the clock (N = T when nothing held the arm back; more when the phase waited)
    theta : (N, n_joints) radians; x : (N, 3 n_hands) metres; y : (N, 3 n_hands) metres (x − o),
        for a task-parameterized skill (N, 3 n_hands · P): the hands seen from each frame
    h : (N, n_hands) hand commands in {0, 1} (P(h = 1 | t) > 0.5 from the BMM) at each posture's
        phase; h_proba : (N, n_hands)
    H : (N,) imitation metric at every step (eq. 12), against the targets at its phase (computed at its
        first read when the compiled rollout made the reproduction: :class:`pbdqp.util.on_read.ComputedOnRead`)
    phase : (N,) the skill step each posture was aimed at (:mod:`pbdqp.control.phase`; 0 … T − 1
        on the clock)
    finished : bool, whether the phase reached the skill's last step (False: max_duration ran out)
    delay : float, seconds the reproduction took beyond the skill's duration
    object_position : (3 n_hands,) metres, the object's point for each hand
    frames : dict name → (4, 4), the task frames' poses (world ← frame); {} for the paper's skill
    stats : dict of per-step solver statistics, arrays of length T − 1: "iterations", "solve_time" (s),
        "n_active", the list "status" and the list "active" of tuples of the active rows' names (the
        compiled kernel counts them only: empty tuples); and "limited_time", the seconds during which a joint
        moved at a velocity bound or sped up at an acceleration bound (what joining a start posture
        away from the learned one costs)
    extrapolation : dict, what of the context lies outside the demonstrated ones (name → "outside",
        "spread", "times", "unit"; :func:`pbdqp.control.outcome.extrapolation`), {} inside, None when
        the skill kept no demonstrations to compare with
    reached : bool, every moment the demonstrations agree on (the grasp's closing, the release, a
        via-point, the end: :func:`pbdqp.control.agreement.moments`) met at its step, the relation
        within 1 cm (or the demonstrations' 3 σ where wider) of their mean (:mod:`pbdqp.control.outcome`)
    final_error : dict relation → {"error", "tolerance"} (m) at the last step, of the relations
        agreed at the end (built at its first read, from the errors judged with ``reached``)
    moments : list of dicts, one per moment: "relation", "kind" (grasp, release, via-point, end),
        "step", "time" (s), "error" and "tolerance" (m), "met" (bool); :attr:`missed` says the misses
        (built at its first read, as ``final_error``)
    diverged : None, or why the reproduction was flagged: a relation's error grew for many steps in
        a row and ended outside its tolerance
    blocked : None, or the obstacle that stopped it (:func:`pbdqp.control.blocking.blocked`): its
        first missed moment came while a body was held at a :class:`pbdqp.qp.Collisions` margin
        ("obstacle", "pair", "posture", "time", "clearance", "margin", "moment"); said first in
        :attr:`missed`
    """

    object_position: np.ndarray
    solver: str
    space: str
    stats: dict = field(default_factory=dict)
    frames: dict = field(default_factory=dict)
    extrapolation: dict | None = None
    reached: bool | None = None
    final_error: dict = ComputedOnRead(OnRead(dict))
    diverged: str | None = None
    moments: list = ComputedOnRead(OnRead(list))
    phase: np.ndarray | None = None
    finished: bool = True
    delay: float = 0.0
    blocked: dict | None = None

    @property
    def missed(self) -> str | None:
        """None, or the moments of agreement this reproduction missed, in one sentence (relation,
        step, time, error: :func:`pbdqp.control.outcome.missed`), what blocked it and that it did
        not finish."""
        said = missed(self.moments)
        if said is not None and self.blocked is not None:
            said = f"{blocking.sentence(self.blocked)}; {said}"
        if self.finished:
            return said
        stop = (f"did not finish: the phase reached step {self.phase[-1]:.1f} after {self.t[-1] - self.t[0]:.2f} s, "
                f"the longest a reproduction waits")
        return stop if said is None else f"{stop}; {said}"

    @property
    def extrapolated(self) -> bool | None:
        """Whether the context lies outside the demonstrated ones (None: not known, no demonstrations kept)."""
        return None if self.extrapolation is None else bool(self.extrapolation)

    @property
    def H_mean(self) -> float:
        """The mean of H over the T steps."""
        return float(np.mean(self.H))


def reproduce(skill: Skill, robot: Robot, object_position: ArrayLike | None, solver: str = "auto", space: str = DEFAULT_SPACE,
              constraints: Sequence = (), theta0: ArrayLike | None = None, tasks: Sequence | None = None,
              damping: float = 1e4, object_velocity: ArrayLike | None = None, fallback: str | None = None,
              max_precision: float = MAX_PRECISION, engine: str = "auto", slack: float | None = None,
              settings: dict | None = None, frames: dict | None = None, limits: bool = True,
              extra_tasks: Sequence = (), phase: bool = True, max_duration: float = MAX_DURATION,
              homing: float | None = None) -> Reproduction:
    """Reproduce a skill for an object position with the greedy optimal controller of VI-C.

    At every step j the unknown u minimises the step cost of eq. 13 (tasks from
    :func:`pbdqp.qp.imitation_tasks`) subject to ``constraints``; θ_j = θ_{j−1} + S u.

    Parameters
    ----------
    skill : Skill
    robot : Robot
    object_position : (3,) one point for every hand (eq. 1), or (3 n_hands,) one per hand, metres
        (None when ``frames`` gives the object's pose)
    solver : "auto" (default: "analytic" without constraints, "active_set" with them), "analytic"
        (no constraints), "active_set" (the compiled dual active-set QP), "proxsuite", or a name in
        ``qpsolvers.available_solvers``
    space : "joint" (default, :data:`pbdqp.control.prepared.DEFAULT_SPACE`: u = θ̇ in all joints,
        plus a damping of the directions never demonstrated, weight ``damping`` in rad⁻², see
        DampingTask) or "latent" (the paper: u = ξ̇^θ)
    constraints : sequence of :mod:`pbdqp.qp` constraints, kept beside ``limits``
    limits : True (default) keeps the robot's joint limits, its URDF's velocity limits and an
        acceleration bound (full speed from rest in 0.2 s) at every step, beside ``constraints``
        (:func:`pbdqp.qp.robot_limits`); False is the paper's unconstrained controller (only
        ``constraints``)
    theta0 : (n_joints,) start posture, where the arm is (default: the generalised θ̂ at t_0,
        clipped into the joint limits); used as it is in both spaces and joined within the limits (a
        start farther outside them than the first step can join raises an InfeasibleStepError naming
        the joint)
    tasks : list of tasks replacing the controller's own (eq. 13's three and, in the joint space, the
        damping: a UserWarning says so)
    extra_tasks : list of tasks added to the controller's own (:class:`pbdqp.qp.Task`: your residual
        M u − c and its weight W); they run on the Python step (the compiled kernel holds eq. 13's)
    object_velocity : (3 n_hands,) ȯ in metres per step (default 0, as in the paper)
    fallback : backend tried when ``solver`` fails at a step (reported in ``stats["status"]``)
    settings : mapping of backend settings for ``solver`` (see :class:`pbdqp.qp.Solver`; an unknown
        name is a TypeError)
    frames : dict name → (4, 4) homogeneous transforms (world ← frame), for a task-parameterized
        skill: the object's pose (default: no rotation, at ``object_position``; its grasp points
        are then its pose applied to the skill's object offsets) and every other frame of the
        skill (required). Each frame's Gaussians are mapped through its pose and the controller
        weighs them all (their product). The paper's skill takes none (a ValueError).
    slack : None (default: an infeasible step raises InfeasibleStepError), or a weight w > 0 for
        the slack mode: every inequality row may be violated by s ≥ 0 at an exact penalty (see
        :func:`pbdqp.qp.slack.with_slack`; w = 10 is plenty for the tasks here), and the largest violation of each
        step is reported in ``stats["violation"]`` (in the rows' units)
    phase : True (default) paces the skill by its phase (:mod:`pbdqp.control.phase`): it slows, down
        to standing still, while the hands lag their aims beyond their tolerances (a far start, a
        binding limit, an obstacle) and runs at the learned pace otherwise, so that nothing held
        back is the clock-driven reproduction exactly; the gripper's commands follow the phase.
        False: the paper's clock (step j aims at time j)
    max_duration : the longest a paced reproduction runs, × the skill's duration (default 3): past it
        the reproduction stops and says it did not finish (``finished``, ``missed``)
    homing : share of the posture's offset from the demonstrated subspace a joint-space step takes
        back (:class:`pbdqp.qp.tasks.DampingTask`); None (default): 1, or 0 (those directions only
        damped) with a :class:`pbdqp.qp.Collisions` among the constraints (:func:`pbdqp.qp.space.homing_of`)
    engine : "auto" runs the whole rollout in the compiled kernel of :mod:`pbdqp.control.kernels`
        (when numba imports) for the "analytic" and "active_set" solvers with the tasks of eq. 13,
        no slack and no fallback, and constraints that compile (JointLimits, VelocityLimits,
        HalfSpace, LinearInequality: :func:`pbdqp.control.kernels.constraint_arrays`); "python" steps
        in Python with pinocchio's kinematics (the path every other case takes). The compiled path
        reports the number of active rows per step in ``stats["n_active"]``, not their names.

    Returns
    -------
    Reproduction

    Raises
    ------
    InfeasibleStepError
        A step's constraint set is infeasible or the solver failed; the message names the step and
        the constraints.
    """
    skill.check_robot(robot)
    constraints = motion_constraints(robot, constraints, limits)
    if engine not in ("auto", "python"):
        raise ValueError(f"engine must be 'auto' or 'python', got {engine!r}")
    solver = resolve_solver(solver, constraints)
    ctx = context(skill, robot.n_hands, object_position, frames)
    odot = None if object_velocity is None else frame_velocity(object_velocity, ctx, robot.n_hands)  # the frames' origins' ȯ
    o = ctx.o[0]
    homing = homing_of(constraints, homing)
    plan = rollout_plan(skill, robot, ctx.rotations[0], space, damping, max_precision, phase, max_duration, homing)
    decision = plan.decision  # the controller's targets' (plan.tc: the weights), H's are plan.tg
    mistake = robot.unit_mistake(o)
    if mistake:
        raise ValueError(f"object_position: {mistake}")
    for sentence in robot.unreachable(o):
        warnings.warn(f"unreachable object: {sentence}; the reproduction will not get there", UserWarning, stacklevel=2)
    theta0 = given_start(robot, theta0)  # its shape said before anything is computed from it
    outside = extrapolation(plan.skill.boxes, ctx.o, ctx.frames, theta0, robot.joint_names, robot.hand_names)
    outside = None if outside is None else outside[0]
    if outside:
        warnings.warn(f"extrapolating: {describe(outside)}", ExtrapolationWarning, stacklevel=2)
    extra_tasks = instances("extra_tasks", extra_tasks)
    # extra frame tasks and tasks of constant form (posture, coupling, velocity damping) join eq. 13's in the compiled rollout
    extras = compiled_extras(extra_tasks, robot, decision) if extra_tasks else None
    rows = compiled_rows(plan.skill.t, robot, solver, constraints, decision.n_u, tasks, engine, slack, fallback, settings,
                         () if extras is not None else extra_tasks)
    run, compiled_failure = None, None
    if rows is not None:  # the tasks of eq. 13 (the hoisted normal equations of plan.weights) in the compiled rollout
        run, compiled_failure = compiled_rollout(plan, robot, ctx, rows, extras, theta0, odot)
    if run is None:
        controller = Controller(skill, robot, solver=solver, space=space, constraints=constraints, tasks=tasks,
                                extra_tasks=extra_tasks, damping=damping, homing=homing, fallback=fallback, max_precision=max_precision,
                                slack=slack, settings=settings, engine="python" if compiled_failure else engine, limits=False,
                                phase=phase, max_duration=max_duration)  # the limits: in constraints
        run = controller_rollout(controller, robot, object_position, theta0, object_velocity, frames, constraints, slack,
                                 compiled_failure)
    theta, X, Y, H, phases, stats, bounds = run
    # the rollout's y = x − o is the paper's y (eq. 1); the task frames' are seen in their own axes
    frames_now, Y = ctx.one(), frame_views(X, ctx) if Y is None else Y
    if H is None:  # eq. 12 against the targets at each phase
        H = step_costs(plan.skill.tg.at(phases), theta, X, Y)
    return judged_reproduction(plan.skill, robot, constraints, theta, X, Y, H, phases, o, solver, space, stats, frames_now, outside,
                               bounds)


def compiled_rollout(plan, robot, ctx, rows, extras, theta0, odot) -> tuple:
    """((θ, x, y or None, H, phases, stats, bounds), None) of the compiled rollout, or (None, why it
    failed): the rollout kernel over the plan's targets, pace and step weights (and the extra tasks'
    ``extras``), the rows ``rows`` of the constraints, from theta0 or the learned start within the
    rows' bounds, the frames' origins moving at ``odot`` (3 n_hands · P,) metres per step (None:
    still); y the kernel's x − o for the paper's skill (None with task frames), H eq. 12 at its
    first read, bounds the rows' speed and speed-up bounds (() where they bound neither)."""
    start, bounded = rows_state(plan, rows)
    start = start if theta0 is None else theta0
    arrays = plan.kernel_arrays if extras is None else kernels.with_extra_tasks(plan.kernel_arrays, extras)
    origins = ctx.origins[0]
    try:
        theta, X, Y, _, n_active, iters, phases, lengths = kernels.rollout_contexts(
            plan.tg, plan.weights, robot.tree, start, origins[None], constraints=rows,
            Odot=None if odot is None else odot[None],
            pace=plan.pace, n_steps=plan.n_steps, arrays=arrays, metric=False)
    except (NotPositiveDefiniteError, InfeasibleStepError) as exc:
        # the compiled step works on the factored normal equations: where they are ill-conditioned
        # (an object metres out of reach) its active set can call a feasible step infeasible; the
        # Python step (the same solver on P itself) decides, and raises if it fails too
        return None, str(exc).removeprefix("context 0, ")
    N = int(lengths[0])  # context 0's postures
    theta, X, phases = theta[0, :N], X[0, :N], phases[0, :N]
    # eq. 12 at the first read of H, of these postures as they are now (copies: the caller may change the fields)
    H = OnRead(kernels.postures_metric, (plan.kernel_arrays, theta.copy(), X.copy(), origins.copy(), phases.copy()))
    stats = {"iterations": iters[0, :N - 1], "solve_time": np.zeros(N - 1), "n_active": n_active[0, :N - 1],
             "status": ["solved"] * (N - 1), "active": [()] * (N - 1), "engine": "numba"}
    return (theta, X, None if ctx.frames else Y[0, :N], H, phases, stats, rows[2:4] if bounded else ()), None


def controller_rollout(controller, robot, object_position, theta0, object_velocity, frames, constraints, slack,
                       compiled_failure) -> tuple:
    """(θ, x, None, None, phases, stats, None) of a :class:`Controller` (the Python step) fed its own
    commands from theta0 (or the learned start) until the skill is done; ``compiled_failure``: why
    the compiled rollout failed before (said in the stats), or None."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)  # warned by reproduce()
        theta, phases = [controller.reset(object_position, theta0=theta0, object_velocity=object_velocity, frames=frames)], [0.0]
    try:
        while not controller.done:
            theta.append(controller.step(theta[-1]))
            phases.append(controller.j)
    except InfeasibleStepError as exc:  # at the first step: was it the start? (asked only when a step fails)
        note = start_outside(robot, theta0, constraints) if len(theta) == 1 else None
        if note is None:
            raise
        raise InfeasibleStepError(f"{exc}; {note}") from None
    theta, phases = np.array(theta), np.array(phases)
    stats = controller.stats()
    if slack is None:
        stats.pop("violation")
    if compiled_failure:  # the compiled step failed where the Python step did not
        stats["compiled"] = f"the compiled step failed ({compiled_failure}); these are the Python step's"
    return theta, robot.hands(theta), None, None, phases, stats, None


def start_outside(robot, theta0, constraints) -> str | None:
    """Why a start posture may be infeasible: the sentence naming ``theta0``'s joint farthest outside
    the posture bounds of ``constraints`` (radians; :func:`pbdqp.qp.constraints.outside_sentence`),
    or None (no theta0, or within them). A start a step or so outside is joined within the limits;
    one farther away cannot be, at the speeds the limits allow, and the first step's error says
    which joint it is."""
    sentence = None if theta0 is None else outside_sentence(robot, theta0, constraints, "theta0")
    return None if sentence is None else sentence + "; start within the limits (robot.clip(theta0)) or pass limits=False"


def judged_reproduction(sp, robot, constraints, theta, X, Y, H, phases, o, solver, space, stats, frames, outside,
                        bounds=None) -> Reproduction:
    """The Reproduction of postures θ (N, n) aimed at the phases (N,) of a skill (its plan ``sp``,
    :class:`pbdqp.control.plan.SkillPlan`): its clock times, the gripper's commands and the hands'
    probabilities at each phase, what the phase did, and its outcome judged (reached, final errors,
    divergence: :func:`pbdqp.control.outcome.judge` against the plan's judgement), the time the
    limits among ``constraints`` shaped (``stats["limited_time"]``, seconds:
    :func:`pbdqp.control.outcome.limited_steps`; ``bounds``, their speed and speed-up bounds when
    already known, e.g. the compiled kernel's, or () when they are known to bound neither: no time
    is limited) and what blocked it; a divergence is warned about."""
    clock = on_clock(phases, sp.T)
    if clock:  # nothing held the skill back: the clock's times and commands
        rep = Reproduction(sp.t.copy(), theta, X, Y, sp.commands.copy(), sp.hands.copy(), H, o, solver, space, stats,
                           frames, outside, phase=np.asarray(phases, float), finished=True, delay=0.0)
    else:
        t = clock_times(sp.t, phases)
        paced = summary(t, phases, sp.T, sp.t)
        rep = Reproduction(t, theta, X, Y, at_phases(sp.commands, phases), at_phases(sp.hands, phases), H, o,
                           solver, space, stats, frames, outside, phase=paced["phase"], finished=paced["finished"],
                           delay=paced["delay"])
    steps = None if clock else np.rint(rep.phase).astype(int)  # paced: each posture at its phase's step
    rep.reached, rep.final_error, rep.moments, rep.diverged = judge(sp.judgement, rep.x, rep.y, rep.object_position, steps=steps,
                                                                    on_read=True)
    rep.stats["limited_time"] = 0.0 if bounds == () else float(limited_steps(rep.theta, rep.t, constraints, robot, bounds=bounds)[1])
    rep.blocked = None if rep.reached else blocking.blocked(rep.moments, rep.theta, rep.t, rep.phase, constraints, sp.T)
    if rep.diverged:
        warnings.warn(f"diverged: {rep.diverged}", DivergenceWarning, stacklevel=3)
    return rep

"""The greedy controller of VI-C as a feedback law: one step per tick from the measured posture.

Each step starts from where the robot *is*: :meth:`Controller.step` takes the measured θ (and, if it
moved, where the object is now), and its engine (:mod:`pbdqp.control.engines`: the compiled tick,
or the Python step that builds the step's problem from the tasks of eq. 13, or your own, and the
constraints) returns the next joint command. :func:`pbdqp.reproduce` on its Python path is
this controller fed its own commands; its compiled path is the same step in the rollout kernel,
tested equal to it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence
import warnings

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ExtrapolationWarning
from ..qp.compiled_step import compiled_extras
from ..qp.problem import StepProblem
from ..qp.solvers import Solver
from ..qp.space import homing_of
from ..qp.tasks import controller_tasks, replaced
from ..util.checks import finite_array, instances
from ..learning.frames import OBJECT
from .context import Contexts, context, frame_velocity, frame_views, object_vector
from .engines import CompiledTick, PythonStep
from .metric import MAX_PRECISION
from .prepared import DEFAULT_SPACE, compiled_rows, given_start, motion_constraints, resolve_solver, start_posture
from .outcome import describe, extrapolation, judge
from .phase import MAX_DURATION, new_wait
from .plan import planned, skill_plan

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..learning.model import Skill


class Controller:
    """The step controller of VI-C, called once per tick.

    Parameters
    ----------
    skill, robot, solver, space, constraints, tasks, extra_tasks, damping, homing, fallback, max_precision,
    slack, settings, limits : as :func:`pbdqp.reproduce` (the limits' velocity and acceleration
    bounds hold per tick at the tick's dt; ``tasks`` or ``extra_tasks`` run the Python engine)
    engine : "auto" runs each step in the compiled rollout kernel (:class:`pbdqp.control.kernels.CompiledStep`,
        the code of reproduce's compiled path) where reproduce would; "python" steps in Python with
        pinocchio's kinematics (every other case)
    phase, max_duration : as :func:`pbdqp.reproduce`: the skill's phase advanced per tick from the
        measured posture (:mod:`pbdqp.control.phase`: a held arm makes the skill wait, a released one
        resumes; False: the clock), and after max_duration × the skill's duration of ticks the
        controller is :attr:`done` without having finished

    Attributes
    ----------
    j : float, the phase: the skill step the controller is at (an integer unless ``step`` was given
        a dt or the phase slowed)
    done : bool, whether the skill's last step has been reached, or max_duration has passed
    finished : bool, whether the skill's last step has been reached
    elapsed : float, seconds of ticks since :meth:`reset`
    H : float, eq. 12 at the last measured state (against the targets of its step)
    status : str, the solver's status of the last step
    engine : "numba" (the compiled tick) or "python", the engine the steps run on
    velocity : (n_joints,) rad/s, the last command's joint velocity (0 after :meth:`reset`: the
        acceleration bound of :class:`pbdqp.qp.AccelerationLimits` ramps up from rest)
    command : (n_joints,) radians, the last command (the start posture after :meth:`reset`). The
        velocity and acceleration limits bound the commands' sequence (command − last command over
        the tick), what a robot's interface checks, whatever the measured posture's lag
    o : (3 n_hands,) metres, the object's point for each hand now
    frames : dict name → (4, 4), the task frames' poses now ({} for the paper's skill)
    extrapolation : dict, what of the context given to :meth:`reset` lies outside the demonstrated
        ones ({} inside, None: no demonstrations kept; warned about at reset)
    diverged : None, or why the measured postures so far were flagged (:meth:`outcome`)

    Examples
    --------
    >>> controller = Controller(skill, robot, space="joint", constraints=[JointLimits(robot)])
    >>> command = controller.reset(object_position)
    >>> while not controller.done:
    ...     command = controller.step(read_joint_encoders(), object_position=track_object())
    """

    def __init__(self, skill: Skill, robot: Robot, solver: str = "auto", space: str = DEFAULT_SPACE, constraints: Sequence = (),
                 tasks: Sequence | None = None, damping: float = 1e4, fallback: str | None = None,
                 max_precision: float = MAX_PRECISION, slack: float | None = None, settings: dict | None = None,
                 engine: str = "auto", limits: bool = True, extra_tasks: Sequence = (), phase: bool = True,
                 max_duration: float = MAX_DURATION, homing: float | None = None) -> None:
        skill.check_robot(robot)
        if engine not in ("auto", "python"):
            raise ValueError(f"engine must be 'auto' or 'python', got {engine!r}")
        self.skill, self.robot = skill, robot
        self.phase, self.max_duration = bool(phase), float(max_duration)
        self.constraints = motion_constraints(robot, constraints, limits)
        self.solver = resolve_solver(solver, self.constraints)
        self.space, self.damping = space, damping
        self.homing = homing_of(self.constraints, homing)
        self.tasks = None if tasks is None else list(tasks)
        self.extra_tasks = instances("extra_tasks", extra_tasks)
        replaced(tasks, space, damping)
        self.runner = Solver(self.solver, fallback=fallback, settings=settings)
        self.slack = slack
        self.plan = skill_plan(skill, robot.hand_names, max_precision)  # what is derived from the skill, once
        self._unposed = self.plan.tg  # the metric H (eq. 12)
        first = planned(self.plan, robot, self._unposed.rotations, space, damping, self.phase, self.max_duration, self.homing)
        # extra frame tasks and tasks of constant form (posture, coupling, velocity damping) join eq. 13's in the compiled tick
        self._extras = compiled_extras(self.extra_tasks, robot, first.decision) if self.extra_tasks and self.tasks is None else None
        self._rows = compiled_rows(self.plan.t, robot, self.solver, self.constraints, first.decision.n_u, self.tasks, engine, slack,
                                   fallback, settings, () if self._extras is not None else self.extra_tasks)
        self.engine = CompiledTick.name if self._rows is not None else PythonStep.name
        self._poses = {np.asarray(self._unposed.rotations, float).tobytes(): self._engines(first)}
        self.tg, self.decision, self._engine, self._python, self._pace = next(iter(self._poses.values()))
        self.j, self.o, self.origins, self.odot, self.frames = 0.0, None, None, None, {}
        self.wait = new_wait()  # the phase's wait (pbdqp.control.phase.next_phase), reset by reset()
        self._last, self._step_dt = self.plan.T - 1, float(self.plan.t[1] - self.plan.t[0])
        self._deadline = first.n_steps * self._step_dt  # seconds
        self.elapsed = 0.0
        self.H, self.status = float("nan"), "not started"
        self._log = {k: [] for k in ("iterations", "solve_time", "n_active", "status", "active", "violation", "H")}
        self._hands = []  # (step, x, o, origins, rotations) of every measured posture, for the outcome
        self._views = []  # the frame views y of the first len(_views) of them (made when first asked for)
        self.command, self.velocity = None, None
        self.extrapolation = None

    def _pose(self, rotations) -> None:
        """Pose the targets in the frames' rotations (P, 3, 3) and make the engine of a step from
        them (:meth:`_engines`), once per rotations."""
        key = np.asarray(rotations, float).tobytes()
        if key not in self._poses:
            self._poses[key] = self._engines(planned(self.plan, self.robot, rotations, self.space, self.damping, self.phase,
                                                     self.max_duration, self.homing))
        self.tg, self.decision, self._engine, self._python, self._pace = self._poses[key]

    def _engines(self, plan) -> tuple:
        """(tg, decision, engine, Python engine, pace) of a pose's rollout plan: the engine of a step
        (:mod:`pbdqp.control.engines`) from its posed targets, ``tg`` the skill's (for H), ``tc`` the
        controller's (:func:`pbdqp.control.agreement.agreed`), its decision space, step weights and pace."""
        own = self.tasks is None and not self.extra_tasks  # eq. 13's tasks: the hoisted normal equations
        python = self._python_step(plan, plan.weights if own else None, own)
        engine = CompiledTick(plan.tg, plan.weights, self.robot.tree, self._rows, self.constraints, self._extras) \
            if self._rows is not None else python
        return plan.tg, plan.decision, engine, python, plan.pace

    def _python_step(self, plan, weights, own) -> PythonStep:
        """The Python engine of a pose's rollout plan: the step's problem from the tasks and the constraints."""
        decision = plan.decision
        tasks = (controller_tasks(decision) if self.tasks is None else self.tasks) + self.extra_tasks
        # the targets of whole steps, made once per pose and tasks (eq. 13's or not) and kept in the plan
        cache = plan.step_targets.setdefault(own, [None] * self.skill.T)
        return PythonStep(self.robot, plan.tg, plan.tc, decision, weights, StepProblem(tasks, self.constraints), self.runner,
                          self.solver, self.constraints, self.slack, cache)

    def step_problem(self, theta_measured: ArrayLike, dt: float | None = None) -> tuple:
        """(state, problem): the step the controller would solve next from ``theta_measured``, built by
        hand and not taken — its :class:`pbdqp.qp.state.StepState` (step j, the posture, the hands,
        the Jacobian, the decision space, the latent ξ, the controller's targets, dt, ȯ, the last
        command's velocity and the lag) and its ``qpsolvers.Problem`` ½uᵀPu + qᵀu s.t. G u ≤ h,
        A u = b in the step unknown u, with the posture's next command θ + S u (S: ``state.S``);
        ``problem.constraint_rows`` names the rows of G. Exactly the problem
        of the Python engine (:mod:`pbdqp.control.engines`; the compiled tick solves the same step,
        tested equal); the object is where the controller last saw it. Solve it with any backend
        (``qpsolvers.solve_problem(problem, "daqp")``) and compare with :meth:`step`.
        """
        self._running("step_problem")
        advance = self._advance(dt)
        python = self._python
        self._write_posture(python.posture, theta_measured)
        state, problem, _, _, _ = python.problem(self.origins, self.odot, self.j, advance, self._step_dt * advance,
                                                 self.velocity, python.posture - self.command, self._pace,
                                                 self.wait.copy())  # not taken: the wait is left as it is
        return state, problem

    def _running(self, call: str) -> None:
        """A ValueError when a step is asked before reset() or after the skill's end."""
        if self.o is None:
            raise ValueError(f"call reset(object_position) before {call}()")
        if self.j >= self._last:
            raise ValueError(f"the skill is done (step {self._last} of {self._last} reached); call reset() to start again")
        if self.done:
            raise ValueError(f"the skill gave up at step {self.j:.1f} of {self._last} after {self.elapsed:.2f} s "
                             f"({self.max_duration:g}× its duration): call reset() to start again")

    def _advance(self, dt) -> float:
        """The skill steps ``dt`` seconds are (default one skill step): the most the phase may advance,
        and on the clock what it does advance (at most to the last step)."""
        advance = 1.0 if dt is None else float(dt) / self._step_dt
        if not advance > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        return advance

    def _write_posture(self, posture, theta_measured) -> None:
        """Write a measured posture into an engine's ``posture`` (a ValueError names a wrong shape)."""
        try:
            posture[:] = theta_measured
            shaped = np.shape(theta_measured) == posture.shape
        except (ValueError, TypeError):
            shaped = False
        if not shaped:
            raise ValueError(f"theta_measured must have {self.robot.n_joints} values, got shape {np.shape(theta_measured)}")

    @property
    def T(self) -> int:
        """Number of steps of the skill."""
        return self.skill.T

    @property
    def done(self) -> bool:
        return self.j >= self._last or (self.phase and self.elapsed >= self._deadline - 1e-9)

    @property
    def finished(self) -> bool:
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
        self.j, self.elapsed = 0.0, 0.0
        self.wait = new_wait()
        for values in self._log.values():
            values.clear()
        self._hands.clear()
        self._views.clear()
        self.velocity = np.zeros(self.robot.n_joints)  # at rest: the acceleration bound ramps up from here
        self.status = "reset"
        theta0 = given_start(self.robot, theta0)  # its shape said before anything is computed from it
        outside = extrapolation(self.plan.boxes, ctx.o, ctx.frames, theta0, self.robot.joint_names, self.robot.hand_names)
        self.extrapolation = None if outside is None else outside[0]
        if self.extrapolation:
            warnings.warn(f"extrapolating: {describe(self.extrapolation)}", ExtrapolationWarning, stacklevel=2)
        self.command = start_posture(self.plan.start, self.robot, theta0, self.constraints)
        return self.command.copy()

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
        self._running("step")
        engine = self._engine
        th = engine.posture
        self._write_posture(th, theta_measured)
        odot = self.odot
        if object_position is not None or frames is not None:
            before = self.origins
            self._set_context(self._moved(object_position, frames))
            odot = self.origins - before
        advance = self._advance(dt)
        if not self.phase:
            advance = min(advance, self._last - self.j)  # the clock: the last tick may be shorter
        seconds = self._step_dt * advance
        if self._engine is not engine:  # the context re-posed the targets: the posture goes to the new pose's engine
            self._engine.posture[:] = th
            engine = self._engine
        tick = engine(self.origins, odot, self.j, advance, seconds, self.velocity, engine.posture - self.command, self._pace,
                      self.wait)
        self.H = tick.H
        self._record(tick.iterations, tick.solve_time, tick.n_active, tick.active, tick.status, tick.violation)
        self._measured(tick.x)
        self.velocity = (tick.command - self.command) / seconds  # the command's, as a robot's interface checks it
        self.command = tick.command.copy()
        self.j = tick.phase
        self.elapsed += seconds
        return tick.command

    def _set_context(self, ctx) -> None:
        self._pose(ctx.rotations[0])
        self.o, self.origins, self.frames, self._rotations = ctx.o[0], ctx.origins[0], ctx.one(), ctx.rotations[0]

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

    def _measured(self, x) -> None:
        """Keep the hands x of a measured posture, with the step and the context, for :meth:`outcome`."""
        self._hands.append((round(self.j), x, self.o, self.origins, self._rotations))

    def outcome(self, theta: ArrayLike | None = None) -> tuple:
        """(reached, final_error, moments, diverged) of the postures measured so far (and ``theta``,
        where the robot is now, at the step the controller is at), each against the targets of the
        nearest whole step, judged as a reproduction's (:func:`pbdqp.control.outcome.judge`): a
        moment of agreement is judged at the posture measured at its step (the first after it when
        none was), and is not met until the controller has come to it, so ``reached`` is True only
        once every moment, the end's included, has been passed and met; (None, {}, [], None) before
        anything was measured."""
        self._views.extend(self._view(record) for record in self._hands[len(self._views):])  # each posture's once
        records, views = list(self._hands), list(self._views)
        if theta is not None:
            records.append((round(self.j), self.robot.hands(finite_array("theta", theta, ndim=1)), self.o, self.origins,
                            self._rotations))
            views.append(self._view(records[-1]))
        if not records:
            return None, {}, [], None
        steps, x, o = np.array([r[0] for r in records]), np.array([r[1] for r in records]), np.array([r[2] for r in records])
        return judge(self.plan.judgement, x, np.array(views), o, steps=steps)

    @staticmethod
    def _view(record) -> np.ndarray:
        """The frame views y (n_x · P,) of one measured posture's hands, in its context's frames."""
        _, x, o, origins, R = record
        return frame_views(x[None], Contexts(o[None], origins[None], R[None], {}))[0]

    @property
    def diverged(self) -> str | None:
        """None, or why the measured postures were flagged (a relation's error grew for many steps in a row)."""
        return self.outcome()[3]

    def _record(self, iterations, solve_time, n_active, active, status, violation):
        self.status = status
        log = self._log
        log["iterations"].append(iterations)
        log["solve_time"].append(solve_time)
        log["n_active"].append(n_active)
        log["status"].append(status)
        log["active"].append(tuple(active))
        log["violation"].append(violation)
        log["H"].append(self.H)

    def stats(self) -> dict:
        """Per-step records since :meth:`reset`: "iterations", "solve_time" (s), "n_active",
        "violation" (slack mode) and "H" (eq. 12 at each measured state) as arrays,
        "status" a list, "active" a list of tuples of the active rows' names (the compiled engine
        counts the active rows, it does not name them: empty tuples)."""
        out = {k: np.array(v) for k, v in self._log.items() if k not in ("status", "active")}
        out["iterations"] = out["iterations"].astype(int)
        out["n_active"] = out["n_active"].astype(int)
        out["status"], out["active"] = list(self._log["status"]), list(self._log["active"])
        return out

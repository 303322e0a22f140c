"""The prepared plan of a skill on a robot: everything derived from them once, passed down.

A reproduction derives much from the skill, the robot and the options before its first step. It
is derived once, in one place, and handed on explicitly:

- :class:`SkillPlan` (per skill, robot's hands and ``max_precision``): the targets of the metric H
  (eq. 12, :func:`pbdqp.control.metric.targets`), what the demonstrations agree on
  (:class:`pbdqp.control.agreement.Agreement`: the moments, the placements) and the controller's
  targets that meet it (:func:`pbdqp.control.agreement.agreed`), what every outcome is judged
  against (:class:`pbdqp.control.outcome.Judgement`), the demonstrated boxes extrapolation is
  measured against, the generalised start θ̂_0 and the skill's clock (times, gripper commands);
- :class:`RolloutPlan` (per pose of the task frames, robot and options): the posed targets, the
  decision space, the step weights of eq. 13 (:class:`pbdqp.qp.lagrange.StepWeights`), the phase's
  pace, the longest run and the compiled kernel's arrays.

:func:`skill_plan` and :func:`rollout_plan` make them at the first call and keep them (the skill
plan beside the skill, :func:`pbdqp.util.derived.derived_of`; its rollout plans in the skill plan
itself); a call then pays only for what its context changes: the object's position, the start
posture, the constraints' rows (:func:`pbdqp.control.prepared.constraint_rows`).
:func:`pbdqp.reproduce`, :func:`pbdqp.reproduce_batch`, :class:`pbdqp.Controller` and
:func:`pbdqp.optimize_trajectory` take their state from here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..qp.lagrange import step_weights
from ..qp.space import HOMING, decision_space
from . import kernels
from .agreement import Agreement, agreed, agreement, learned_spread
from .metric import MAX_PRECISION, targets_of
from .outcome import Judgement, demonstrated_boxes, judgement_of
from .phase import PHASE_GAIN, max_steps, pace
from ..util.derived import derived_of


@dataclass(frozen=True, eq=False)
class SkillPlan:
    """What every reproduction of a skill on a robot shares, whatever its options and context.

    Attributes
    ----------
    tg : Targets, the metric H's (eq. 12), unposed; tc : Targets, the controller's (its weights met
        at the moments: :func:`pbdqp.control.agreement.agreed`), unposed
    agreement : Agreement, what the demonstrations agree on (the moments, the placements)
    judgement : Judgement, what the outcome is judged against
    boxes : dict or None, the demonstrated boxes (:func:`pbdqp.control.outcome.demonstrated_boxes`)
    start : (n_joints,) the generalised θ̂_0 = A^θ ξ̂^θ_0 + θ̄, radians (read-only)
    t : (T,) the skill's times, seconds; commands : (T, n_hands) its gripper commands in {0, 1};
        hands : (T, n_hands) P(h = 1 | t)
    max_precision : float; hand_names : tuple of the robot's hands
    """

    tg: object
    tc: object
    agreement: Agreement
    judgement: Judgement
    boxes: dict | None
    start: np.ndarray
    t: np.ndarray
    commands: np.ndarray
    hands: np.ndarray
    max_precision: float
    hand_names: tuple
    rollouts: dict = field(default_factory=dict, repr=False)

    @property
    def T(self) -> int:
        """The skill's number of steps."""
        return len(self.t)


def skill_plan(skill, hand_names, max_precision: float) -> SkillPlan:
    """The :class:`SkillPlan` of ``skill`` for a robot with hands ``hand_names`` and weights of at
    most ``max_precision``, made at the first call and kept beside the skill (it refers to no skill:
    the entry goes with it)."""
    key = (tuple(hand_names), float(max_precision))
    store = derived_of(skill).setdefault("plans", {})
    plan = store.get(key)
    if plan is None:
        references = skill.references()
        tg = targets_of(references, skill.frame_models, max_precision)
        default = tg if max_precision == MAX_PRECISION else targets_of(references, skill.frame_models)
        ag = agreement(skill, default)
        learned, tc = learned_spread(tg, ag.rows), agreed(tg, ag)
        boxes, judged = demonstrated_boxes(skill), judgement_of(skill, learned, ag, hand_names)
        start = tg.A["theta"] @ tg.xi_hat["theta"][0] + tg.mean["theta"]
        t, commands, hands = np.array(skill.t, float), skill.hand_commands(), skill.hands()
        for a in (start, t, commands, hands):
            a.setflags(write=False)  # shared by every reproduction: copied where handed out
        plan = store[key] = SkillPlan(tg, tc, ag, judged, boxes, start, t, commands, hands, float(max_precision), tuple(hand_names))
    return plan


@dataclass(frozen=True, eq=False)
class RolloutPlan:
    """What every rollout of a skill on a robot in one pose of its frames, with one set of options,
    shares.

    Attributes
    ----------
    skill : SkillPlan it was planned from
    tg : Targets, the metric H's (eq. 12), posed; tc : Targets, the controller's, posed
    decision : DecisionSpace; weights : StepWeights of tc in it
    pace : the kernel's pace arguments (:func:`pbdqp.control.phase.pace`; the clock's without a phase)
    n_steps : int, the most steps a rollout takes (:func:`pbdqp.control.phase.max_steps`)
    kernel_arrays : tuple, the robot's tree and the skill's arrays as the compiled rollout takes
        them (:meth:`KinematicTree.arrays`, :func:`pbdqp.control.kernels.skill_arrays`; () without numba)
    robot : the robot it was planned for (kept: the plan's key holds its identity)
    rows_states, step_targets : what its rollouts keep (:func:`rows_state`; the Python step's targets
        of whole steps, :class:`pbdqp.control.engines.PythonStep`)
    """

    skill: SkillPlan
    tg: object
    tc: object
    decision: object
    weights: object
    pace: tuple
    n_steps: int
    kernel_arrays: tuple
    robot: object = field(repr=False)
    rows_states: dict = field(default_factory=dict, repr=False)
    step_targets: dict = field(default_factory=dict, repr=False)

    @property
    def judgement(self) -> Judgement:
        """What the outcome is judged against (the skill plan's)."""
        return self.skill.judgement


def rollout_plan(skill, robot, rotations, space: str, damping: float, max_precision: float, phase: bool,
                 max_duration: float, homing: float = HOMING) -> RolloutPlan:
    """The :class:`RolloutPlan` of ``skill`` on ``robot`` with its frames turned by ``rotations``
    (P, 3, 3) (identities for the paper's skill), kept in its :func:`skill_plan` under the robot's
    identity, the pose and the options (``space``, ``damping`` rad⁻², ``max_precision``, ``phase``
    True: paced by :data:`pbdqp.control.phase.PHASE_GAIN`, ``max_duration`` × the skill's duration,
    ``homing``: :func:`pbdqp.qp.space.homing_of` the constraints)."""
    sp = skill_plan(skill, robot.hand_names, max_precision)
    return planned(sp, robot, rotations, space, damping, phase, max_duration, homing)


def planned(sp: SkillPlan, robot, rotations, space: str, damping: float, phase: bool, max_duration: float,
            homing: float = HOMING) -> RolloutPlan:
    """The :class:`RolloutPlan` of a skill plan ``sp`` (:func:`rollout_plan`)."""
    tc = sp.tc.posed(rotations)  # itself in the pose it was learned in
    key = (id(robot), space, float(damping), bool(phase), max_duration if phase else None, float(homing), id(tc))
    plan = sp.rollouts.get(key)
    if plan is None or plan.robot is not robot or plan.tc is not tc:
        tg = sp.tg.posed(rotations)
        decision = decision_space(tc, space, damping, homing)
        weights = step_weights(tc, decision)
        n_steps, paced = max_steps(sp.T, max_duration if phase else None), pace(tc, sp.agreement, sp.judgement, PHASE_GAIN if phase else None)
        arrays = (robot.tree.arrays(), *kernels.skill_arrays(tg, weights)) if kernels.available() else ()
        plan = sp.rollouts[key] = RolloutPlan(sp, tg, tc, decision, weights, paced, n_steps, arrays, robot)
    return plan


def rows_state(plan: RolloutPlan, rows: tuple) -> tuple:
    """(θ̂_0, bounded) of the compiled constraint rows ``rows``
    (:func:`pbdqp.control.kernels.constraint_arrays`): the learned start clipped into their posture
    bounds lo, hi (the numbers of :func:`pbdqp.control.prepared.start_posture`: clipping into each
    box in turn is clipping into their intersection when it is not empty; when it is, the first step
    is infeasible either way), and whether they bound some joint's speed or speed-up (else no step can be at such a bound:
    :func:`pbdqp.control.outcome.limited_steps` has nothing to find). Kept with the plan for the
    rows object (the rows of the robot's own limits are one object per robot; a user's, one per set
    of values: the last eight are kept)."""
    states = plan.rows_states
    kept = states.get(id(rows))
    if kept is None or kept[0] is not rows:
        if len(states) >= 8:
            states.pop(next(iter(states)))
        lo, hi, vel, acc = rows[:4]
        kept = states[id(rows)] = (rows, np.minimum(np.maximum(plan.skill.start, lo), hi),
                                   bool(np.isfinite(vel).any() or np.isfinite(acc).any()))
    return kept[1], kept[2]

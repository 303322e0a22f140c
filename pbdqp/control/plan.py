"""The rollout of one skill on one robot, planned once per pose and options.

Everything a reproduction settles from the skill, the robot and its options alone — the posed
targets of the metric H and of the controller (:meth:`Targets.posed`), the decision space, the
step weights of eq. 13 (:class:`pbdqp.qp.lagrange.StepWeights`), the phase's pace, the longest
run, the outcome's :class:`pbdqp.control.outcome.Judgement` and the compiled kernel's arrays of
the skill and the robot's tree — is a :class:`RolloutPlan`, made at the first call and kept with
the posed controller targets (one per pose of the task frames: the paper's skill has one). A
call then pays only for what its context changes: the object's position, the start posture, the
constraints' rows (:func:`pbdqp.control.prepared.constraint_rows`: kept with the robot for its own
limits, read again for a user's constraints).

:func:`pbdqp.reproduce`, :func:`pbdqp.reproduce_batch` and :class:`pbdqp.Controller` all take
their per-pose state from here; each part is the cached function it was (``targets``,
``agreed_targets``, ``decision_space``, ``step_weights``, ``pace``, ``judgement``), looked up
once per plan instead of once per call.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..qp.lagrange import step_weights
from ..qp.space import HOMING, decision_space
from . import kernels
from .agreement import agreed_targets
from .metric import targets
from .outcome import Judgement, judgement
from .phase import PHASE_GAIN, max_steps, pace
from .prepared import start_posture
from ..util.derived import derived_of


@dataclass(frozen=True, eq=False)
class RolloutPlan:
    """What every rollout of a skill on a robot in one pose of its frames, with one set of options,
    shares.

    Attributes
    ----------
    tg : Targets, the metric H's (eq. 12), posed; tc : Targets, the controller's (its weights:
        :mod:`pbdqp.control.agreement`), posed
    decision : DecisionSpace; weights : StepWeights of tc in it
    pace : the kernel's pace arguments (:func:`pbdqp.control.phase.pace`; the clock's without a phase)
    n_steps : int, the most steps a rollout takes (:func:`pbdqp.control.phase.max_steps`)
    judgement : Judgement, what the outcome is judged against
    kernel_arrays : tuple, the robot's tree and the skill's arrays as the compiled rollout takes
        them (:meth:`KinematicTree.arrays`, :func:`pbdqp.control.kernels.skill_arrays`; () without numba)
    robot : the robot it was planned for (kept: the plan's key holds its identity)
    """

    tg: object
    tc: object
    decision: object
    weights: object
    pace: tuple
    n_steps: int
    judgement: Judgement
    kernel_arrays: tuple
    robot: object = field(repr=False)


def rollout_plan(skill, robot, rotations, space: str, damping: float, max_precision: float, phase: bool,
                 max_duration: float, homing: float = HOMING) -> RolloutPlan:
    """The :class:`RolloutPlan` of ``skill`` on ``robot`` with its frames turned by ``rotations``
    (P, 3, 3) (identities for the paper's skill), kept with the posed controller targets under the
    robot's identity and the options (``space``, ``damping`` rad⁻², ``max_precision``, ``phase``
    True: paced by :data:`pbdqp.control.phase.PHASE_GAIN`, ``max_duration`` × the skill's duration,
    ``homing``: :func:`pbdqp.qp.space.homing_of` the constraints)."""
    key = (id(robot), space, float(damping), float(max_precision), bool(phase), max_duration if phase else None, float(homing))
    tc = None
    if skill.frames is not None:  # a task-parameterized skill: one plan per posed targets too
        tc = agreed_targets(skill, max_precision).posed(rotations)
        key += (id(tc),)
    # kept beside the skill (a plan refers to its targets and robot, never to the skill: the entry goes with it)
    plans = derived_of(skill).setdefault("_rollout_plans", {})
    plan = plans.get(key)
    if plan is None or plan.robot is not robot or (tc is not None and plan.tc is not tc):
        tc = agreed_targets(skill, max_precision).posed(rotations) if tc is None else tc
        tg = targets(skill, max_precision).posed(rotations)
        decision = decision_space(tc, space, damping, homing)
        weights = step_weights(tc, decision)
        paced = pace(skill, tc, robot.hand_names, max_precision, PHASE_GAIN if phase else None)
        arrays = (robot.tree.arrays(), *kernels.skill_arrays(tg, weights)) if kernels.available() else ()
        plan = plans[key] = RolloutPlan(tg, tc, decision, weights, paced, max_steps(skill.T, max_duration if phase else None),
                                        judgement(skill, robot.hand_names, max_precision), arrays, robot)
    return plan


def rows_state(plan: RolloutPlan, skill, rows: tuple) -> tuple:
    """(θ̂_0, bounded) of the compiled constraint rows ``rows``
    (:func:`pbdqp.control.kernels.constraint_arrays`): the learned start clipped into their posture
    bounds lo, hi (:func:`pbdqp.control.prepared.start_posture` with those bounds), and whether they
    bound some joint's speed or speed-up (else no step can be at such a bound:
    :func:`pbdqp.control.outcome.limited_steps` has nothing to find). Kept with the plan for the
    rows object (the rows of the robot's own limits are one object per robot; a user's, one per set
    of values: the last eight are kept)."""
    states = derived_of(plan).setdefault("_rows_states", {})
    kept = states.get(id(rows))
    if kept is None or kept[0] is not rows:
        if len(states) >= 8:
            states.pop(next(iter(states)))
        lo, hi, vel, acc = rows[:4]
        kept = states[id(rows)] = (rows, start_posture(skill, plan.robot, None, bounds=(lo, hi)),
                                   bool(np.isfinite(vel).any() or np.isfinite(acc).any()))
    return kept[1], kept[2]

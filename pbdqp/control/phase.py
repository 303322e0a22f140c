"""A skill that waits for the robot: the phase s, the skill's own time, which slows while the hands lag.

The paper's controller runs on the clock: step j follows the targets of time j whatever the arm did,
so an arm held back (a far start joined within the limits, a binding bound, a push, an obstacle)
meets the grasp on time but away from the object. Here every step advances a phase s (a skill
step, fractional between whole steps; s_0 = 0) and aims at the targets at s (ξ̂ and W interpolated
linearly between whole steps: :meth:`pbdqp.control.metric.Targets.at`)::

    e = max_r ‖v_r(θ) − v̂_r(s)‖ / tol_r(s)        (the posture the step starts from, at its phase)
    rate = 1                                     if e ≤ 1
         = 1 / (1 + PHASE_GAIN (e − 1)²)         otherwise
    s ← min(s + rate · advance, T − 1)           (advance: the tick's length in skill steps, 1 in a rollout)

r runs over the relations the demonstrations agree on at a moment (:func:`pbdqp.control.agreement.moments`:
a grasp, a release, a via-point, the end), over the moment's window (the M − 1 steps either side
of it; a relation outside every window does not pace the skill: tol = ∞). v̂_r(s) is where the
controller aims it at s (the demonstrations' own mean there, :func:`pbdqp.control.agreement.agreed_targets`)
and tol_r(s) = max(1 cm, 3 σ_r(s)) the tolerance the moment is judged with
(:func:`pbdqp.control.outcome.tolerance`), σ_r the largest standard deviation of the relation's
covariance there; at the moment's own step MOMENT_GATE = ½ of it, so the skill passes the moment
at the learned pace only with a margin to the tolerance it is judged with (the shipped tasks'
clock-driven reproductions meet their moments within 0.1–4.5 mm: the gate leaves them untouched).
The hand paths between the moments are not looked at: in a new context the controller trades them
against the hand–object relations on purpose (a held-out reach's hand path lies outside the
demonstrated ones), so a lag there is no reason to wait; what the skill must not pass late is a
moment. So a relation the demonstrations agree on (σ of millimetres) holds the
phase once it lags by more than a centimetre; one they spread on (σ of centimetres) lets it run.
The rule is a DMP's phase stopping (Ijspeert et al., Neural Computation 2013: τṡ = −αs / (1 + α_e ‖e‖²))
with a dead band: within the tolerances the rate is exactly 1, so a reproduction that nothing
holds back is the clock-driven one, bit for bit. PHASE_GAIN = 4 halves the pace at 1.5 tolerances
and nearly stops it (rate 0.2) at 2. The phase never advances more than the clock (it catches up
at most at the learned pace: the skill's own speeds are never exceeded), and stops at the last
step; a reproduction gives up after MAX_DURATION times the skill's steps and says it did not finish.

Waiting is for an arm that gets there (:func:`pbdqp.control.kernels.phase.waited_rate`): a wait
whose lag has not shrunk by STALL_PROGRESS = 10 % of its excess over the tolerance within a window of
STALL_WINDOW = 0.2 of the skill's steps ends, the phase goes on at the learned pace and the moment is
judged missed, with its error; and the waits of one reproduction add up to at most WAIT_BUDGET = ½ of
the skill's steps. Ticks where the measured posture lags its command by more than HELD = 1 mrad
(an arm held back) count in neither: a held arm is waited for, up to MAX_DURATION.

The gripper's commands follow the phase: the hand closes when the phase reaches the grasp.
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics.compiled import kernel_array
from .agreement import learned_spread
from . import kernels
from .kernels import phase as compiled
from .outcome import tolerance

#: The rate's gain beyond the tolerances: rate = 1 / (1 + PHASE_GAIN (e − 1)²).
PHASE_GAIN = 4.0
#: At the step of a moment of agreement, the share of its relation's tolerance within which the phase
#: passes it at the learned pace (the moment is then judged with the whole tolerance: a margin).
MOMENT_GATE = 0.5
#: The longest a paced reproduction runs, in units of the skill's duration.
MAX_DURATION = 3.0


def pace(tc, ag, J, gain: float = PHASE_GAIN) -> tuple:
    """The kernel's pace arguments of the controller's (posed) targets ``tc``, the moments of ``ag``
    (:class:`pbdqp.control.agreement.Agreement`) and the judgement ``J``
    (:class:`pbdqp.control.outcome.Judgement`: the relations' columns): (gain, aims (T, R, 3)
    metres, tolerances (T, R) metres, columns (3R,) of each relation in [x, y]); ``gain`` None: the
    clock (a rate of 1 at every step). Made once per rollout plan
    (:attr:`pbdqp.control.plan.RolloutPlan.pace`)."""
    if gain is None:
        return CLOCK
    aims, sigma = learned_spread(tc, ag.rows)
    within = np.array(tolerance(sigma), float)
    tolerances = np.full_like(within, np.inf)  # a relation no moment holds does not pace the skill
    for m in ag.moments:  # over its window; its step passed only within MOMENT_GATE of its tolerance
        steps = list(m.window)
        tolerances[steps, m.relation] = np.minimum(tolerances[steps, m.relation], within[steps, m.relation])
    for m in ag.moments:
        tolerances[m.step, m.relation] = MOMENT_GATE * within[m.step, m.relation]
    return float(gain), kernel_array(aims, float), kernel_array(tolerances, float), kernel_array(J.columns, np.int64)


#: The clock's pace: no lag is looked at, the rate is 1.
CLOCK = kernels.CLOCK


#: The phase's wait state before any wait: :func:`pbdqp.control.kernels.phase.new_wait`.
new_wait = compiled.new_wait


def next_phase(pace_args, x, y, phase: float, advance: float, last: int, wait=None, lag=None) -> float:
    """The phase after a step of ``advance`` skill steps from the posture whose hands are x (n_x,)
    and y (the hands less the frames' origins, (n_x · P,), in the targets' axes) at ``phase``:
    the rule of the module docstring, the kernel's own functions. ``wait`` (4,) the wait state
    (:func:`new_wait`; updated in place; None: a new one, not kept) and ``lag`` (n,) the measured
    posture less the last command (radians; None: 0)."""
    gain, aims, tolerances, columns = pace_args
    k, a = compiled.split(float(phase), int(last))
    if gain < 0:
        rate = 1.0
    else:
        ratio = compiled.lag_ratio(np.ascontiguousarray(x, float), np.ascontiguousarray(y, float), aims, tolerances, columns, k, a)
        rate = compiled.waited_rate(ratio, compiled.rate(ratio, gain), new_wait() if wait is None else wait,
                                    np.zeros(1) if lag is None else np.ascontiguousarray(lag, float), float(advance), int(last))
    return compiled.advanced(float(phase), rate, float(advance), int(last))


def on_clock(phases, T: int) -> bool:
    """Whether a reproduction's phases (N,) are the clock's 0 … T − 1 (nothing held the skill back;
    None: no phase). The phase advances by at most one step per step, so T postures from 0 to T − 1
    are the clock's."""
    return phases is None or (len(phases) == T and phases[0] == 0 and phases[-1] == T - 1)


def max_steps(T: int, max_duration: float | None) -> int:
    """The most steps a reproduction of a T-step skill takes: T − 1 on the clock (``max_duration``
    None), else max_duration × (T − 1)."""
    if max_duration is None:
        return T - 1
    if not max_duration >= 1.0:
        raise ValueError(f"max_duration must be ≥ 1 (times the skill's duration), got {max_duration}")
    return math.ceil(max_duration * (T - 1))


def clock_times(t, phases) -> np.ndarray:
    """The clock's times (N,) seconds of the postures of a paced reproduction: t_0, then each step the
    period of the skill step its phase is in (the skill's times t (T,) on the clock)."""
    phases = np.asarray(phases, float)
    dts = np.diff(t)
    k = np.minimum(phases[:-1].astype(int), len(dts) - 1)
    return np.concatenate([[t[0]], t[0] + np.cumsum(dts[k])])


def at_phases(values, phases) -> np.ndarray:
    """Per-step values (T, ...) of the skill (the gripper's commands, the hands' probabilities) at
    the postures' phases (N,): the whole step each phase has reached (a hand closes when the phase
    reaches the grasp, not before)."""
    values = np.asarray(values)
    k = np.minimum(np.floor(np.asarray(phases, float) + 1e-9).astype(int), len(values) - 1)
    return values[k]


def summary(t, phases, T: int, t_skill) -> dict:
    """What the phase did: "finished" (the last step reached), "delay" seconds (the reproduction's
    duration less the skill's) and "phase" the skill step of every posture (N,)."""
    phases = np.asarray(phases, float)
    return {"finished": bool(phases[-1] >= T - 1 - 1e-9), "delay": float((t[-1] - t[0]) - (t_skill[-1] - t_skill[0])),
            "phase": phases}

"""The phase's arithmetic (:mod:`pbdqp.control.phase`), written once as scalar loops: a phase's
whole step and fraction, its advance, how far the hands lag their aims, the phase's rate from that
lag, and the targets between two whole steps.
Each function is plain Python, compiled by numba where it imports (the compiled form is what every
path calls, the rollout kernel and the Python step alike; the plain one is the same code).

This module holds compiled code only (numba's cache of a function is keyed by its file).
"""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled


def lag_ratio_py(x, y, aims, tolerances, columns, k, a):
    """The largest lag of the hand relations over their tolerances at the phase k + a.

    x (n_x,) the hands, y (n_y,) the hands seen from the frames' origins (the kernel's y = E x − o),
    metres; aims (T, R, 3) the relations' aims at every step and tolerances (T, R) metres; columns
    (3 R,) each relation's coordinates in [x, y]; k a whole step, 0 ≤ a < 1 the fraction to step
    k + 1 (aims and tolerances interpolated linearly). Returns max_r ‖v_r − aim_r‖ / tol_r."""
    nx = x.shape[0]
    worst = 0.0
    for r in range(aims.shape[1]):
        s = 0.0
        for c in range(3):
            col = columns[3 * r + c]
            v = x[col] if col < nx else y[col - nx]
            aim = aims[k, r, c] if a == 0.0 else (1.0 - a) * aims[k, r, c] + a * aims[k + 1, r, c]
            d = v - aim
            s += d * d
        tol = tolerances[k, r] if a == 0.0 else (1.0 - a) * tolerances[k, r] + a * tolerances[k + 1, r]
        ratio = np.sqrt(s) / tol
        if ratio > worst:
            worst = ratio
    return worst


def rate_py(ratio, gain):
    """The phase's rate (skill steps per step, 0 < rate ≤ 1) at a lag ``ratio`` (:func:`lag_ratio`):
    the learned pace while every relation is within its tolerance (ratio ≤ 1), else
    1 / (1 + gain (ratio − 1)²); ``gain`` < 0: the clock (always 1)."""
    if gain < 0.0 or ratio <= 1.0:
        return 1.0
    e = ratio - 1.0
    return 1.0 / (1.0 + gain * e * e)


#: The window (a fraction of the skill's T − 1 steps) over which a wait must make progress:
#: :func:`waited_rate_py`.
STALL_WINDOW = 0.2
#: The share of its excess over the tolerance (ratio − 1) by which the lag ratio must fall within a
#: window for the wait to go on.
STALL_PROGRESS = 0.1
#: Radians: a measured posture farther than this from the last command in some joint is held back
#: (the arm did not follow its command): its steps do not count in the window nor in the budget.
HELD = 1e-3
#: The most the phase waits in all, over every moment of one reproduction, for an arm that follows
#: its commands: a fraction of the skill's T − 1 steps (the reproduction then lasts at most
#: 1 + WAIT_BUDGET × the skill's duration, plus the ticks it waited for a held arm).
WAIT_BUDGET = 0.5
#: The length of :func:`waited_rate_py`'s state.
WAIT_STATE = 4


def new_wait(count=None):
    """The phase's wait state before any wait: (4,), or (count, 4) for ``count`` contexts
    (:func:`waited_rate_py`)."""
    wait = np.zeros(WAIT_STATE if count is None else (count, WAIT_STATE))
    wait[..., 0] = np.inf
    wait[..., 2] = np.inf
    return wait


def waited_rate_py(ratio, rate, wait, lag, advance, last):
    """The phase's rate after its wait is looked at: ``rate`` (:func:`rate_py` of ``ratio``) while
    waiting helps, 1 (the learned pace) once it does not. A wait (ratio > 1) is looked at per window
    of :data:`STALL_WINDOW` × ``last`` skill steps of the arm following its commands: where the
    window's smallest lag ratio has not brought the excess over the tolerance (ratio − 1) below
    1 − :data:`STALL_PROGRESS` of the wait's best before the window, the controller's own steps
    have stopped bringing the hands closer, and the phase goes on at its pace until every relation
    is back within its tolerance at a moment (the moment then judged missed, with its error; a
    later moment's wait starts given up while none has been met since). Steps where the
    measured posture lags its last command by more than :data:`HELD` in some joint (an arm held
    back: ``lag`` (n,) θ less the command, radians) do not count: a held arm is waited for.
    Whatever the windows show, the waits of one reproduction for an arm that follows its commands
    add up to at most :data:`WAIT_BUDGET` × ``last`` skill steps (the steps the phase fell behind
    the clock); past that the phase goes on unless the arm is held.
    ``wait`` (4,) holds (the best ratio before the window, ∞: no wait; the steps into the window,
    −1: waiting given up; the best ratio in the window; the skill steps waited so far, the held
    arm's excepted) and is updated in place (:func:`new_wait`)."""
    if ratio == 0.0:  # no moment's window here (every tolerance ∞): nothing to wait for, the wait kept
        return rate
    if ratio <= 1.0:
        wait[0] = np.inf
        wait[1] = 0.0
        wait[2] = np.inf
        return rate
    if wait[1] < 0.0:
        return 1.0
    held = False
    for i in range(lag.shape[0]):
        if abs(lag[i]) > HELD:
            held = True
    if held:  # waited for, whatever the window or the budget say
        return rate
    if wait[3] >= WAIT_BUDGET * last:
        return 1.0
    if wait[0] == np.inf:
        wait[0] = ratio
        wait[1] = 0.0
        wait[2] = ratio
    else:
        if ratio < wait[2]:
            wait[2] = ratio
        wait[1] += advance
        if wait[1] >= STALL_WINDOW * last:
            if wait[2] - 1.0 > (1.0 - STALL_PROGRESS) * (wait[0] - 1.0):
                wait[1] = -1.0
                return 1.0
            wait[0] = wait[2]
            wait[1] = 0.0
    room = WAIT_BUDGET * last - wait[3]  # the budget's last step waits only what is left of it
    if (1.0 - rate) * advance > room:
        rate = 1.0 - room / advance
    wait[3] += (1.0 - rate) * advance
    return rate


def split_py(ph, last):
    """(k, a): the whole step k ≤ ``last`` of the phase ``ph`` and its fraction a of the way to
    k + 1 (0 at the last step)."""
    k = min(int(ph), last)
    return k, (ph - k if k < last else 0.0)


def advanced_py(ph, rate, advance, last):
    """The phase after a step: ph + rate · advance, at most ``last`` (a sum of fractional ticks that
    falls short of it by rounding, within 1e-9, is the last step)."""
    nxt = ph + rate * advance
    return float(last) if nxt > last - 1e-9 else nxt


def blend_rows_py(arr, k, a, out):
    """out (D,) = arr[k] (a = 0) or (1 − a) arr[k] + a arr[k + 1], for arr (T, D)."""
    for i in range(arr.shape[1]):
        out[i] = arr[k, i] if a == 0.0 else (1.0 - a) * arr[k, i] + a * arr[k + 1, i]


def blend_blocks_py(arr, k, a, out):
    """out (D, E) = arr[k] (a = 0) or (1 − a) arr[k] + a arr[k + 1], for arr (T, D, E)."""
    for i in range(arr.shape[1]):
        for c in range(arr.shape[2]):
            out[i, c] = arr[k, i, c] if a == 0.0 else (1.0 - a) * arr[k, i, c] + a * arr[k + 1, i, c]


def stack_factors_py(arr, k, a, out):
    """out (2D, E) = [√(1 − a) arr[k]; √a arr[k + 1]] for arr (T, D, E): outᵀ out = (1 − a)
    arr[k]ᵀ arr[k] + a arr[k + 1]ᵀ arr[k + 1], the blend of the matrices whose factors arr holds
    (as :func:`blend_blocks_py` blends the matrices themselves)."""
    D = arr.shape[1]
    wk, wn = np.sqrt(1.0 - a), np.sqrt(a)
    for i in range(D):
        for c in range(arr.shape[2]):
            out[i, c] = wk * arr[k, i, c]
            out[D + i, c] = wn * arr[k + 1, i, c]


if compiled.available():
    from numba import njit

    split = njit(**compiled.IN_PLACE)(split_py)
    advanced = njit(**compiled.IN_PLACE)(advanced_py)
    lag_ratio = njit(**compiled.IN_PLACE)(lag_ratio_py)
    rate = njit(**compiled.IN_PLACE)(rate_py)
    blend_rows = njit(**compiled.IN_PLACE)(blend_rows_py)
    blend_blocks = njit(**compiled.IN_PLACE)(blend_blocks_py)
    stack_factors = njit(**compiled.IN_PLACE)(stack_factors_py)
    waited_rate = njit(**compiled.IN_PLACE)(waited_rate_py)
else:
    split, advanced, lag_ratio, rate, blend_rows, blend_blocks, stack_factors = split_py, advanced_py, lag_ratio_py, rate_py, \
        blend_rows_py, blend_blocks_py, stack_factors_py
    waited_rate = waited_rate_py

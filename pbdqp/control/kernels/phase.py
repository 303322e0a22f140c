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
else:
    split, advanced, lag_ratio, rate, blend_rows, blend_blocks, stack_factors = split_py, advanced_py, lag_ratio_py, rate_py, \
        blend_rows_py, blend_blocks_py, stack_factors_py

"""The arithmetic of a reproduction's outcome (:mod:`pbdqp.control.outcome`), written once as
scalar loops: the steps the limits shaped, and the errors of the hand relations with the runs of
growing error that count as divergence. Each function is plain Python, compiled by numba where it
imports (the compiled form is what every path calls; the plain one is the same code), so a
reproduction's judgement costs microseconds instead of some forty small numpy calls.

This module holds compiled code only (numba's cache of a function is keyed by its file).
"""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled

#: Relative slack of a bound: a joint at 1 − 1e-6 of its bound is at the bound.
AT_BOUND = 1.0 - 1e-6


def limited_py(theta, dt, vel, acc, out):
    """out (N, T − 1) bool: step j of reproduction b moved some joint at its speed bound, |v| ≥
    vel (1 − 1e-6), or sped it up at its acceleration bound, |v| > |v_prev| + 1e-12 and
    |v − v_prev| ≥ acc dt_j (1 − 1e-6), with v = (θ_{j+1} − θ_j) / dt_j and v_prev the step
    before's (0 before the first: from rest). θ (N, T, n) radians, dt (T − 1,) seconds, vel (n,)
    rad/s and acc (n,) rad/s² (inf: no bound)."""
    N, T, n = theta.shape
    for b in range(N):
        for j in range(T - 1):
            flag = False
            for i in range(n):
                v = (theta[b, j + 1, i] - theta[b, j, i]) / dt[j]
                if abs(v) >= vel[i] * AT_BOUND:
                    flag = True
                    break
                prev = (theta[b, j, i] - theta[b, j - 1, i]) / dt[j - 1] if j > 0 else 0.0
                if abs(v) > abs(prev) + 1e-12 and abs(v - prev) >= acc[i] * dt[j] * AT_BOUND:
                    flag = True
                    break
            out[b, j] = flag


def relation_errors_py(values, mean, keep, steps, tolerance, errors, run):
    """The relations' errors of N reproductions and their first divergence.

    values (N, T', R, 3) the relations' values, mean (T', R, 3) their learned means, keep (K,) the
    relations watched for divergence, ``steps`` the run that counts as divergence, tolerance (T', R)
    metres. Writes errors (N, T', R) = ‖values − mean‖ and run (N, 2): (k, j), the first watched
    relation keep[k] (in the order of ``keep``) whose error grew at ``steps`` steps in a row while
    outside its tolerance, the run ending at step j + 1; (−1, −1) when none."""
    N, T, R = values.shape[0], values.shape[1], values.shape[2]
    for b in range(N):
        for j in range(T):
            for r in range(R):
                s = 0.0
                for c in range(3):
                    d = values[b, j, r, c] - mean[j, r, c]
                    s += d * d
                errors[b, j, r] = np.sqrt(s)
        run[b, 0], run[b, 1] = -1, -1
        if T <= steps:
            continue
        for k in range(keep.shape[0]):
            r = keep[k]
            count = 0
            for j in range(T - 1):
                if errors[b, j + 1, r] - errors[b, j, r] > 1e-9 and errors[b, j, r] > tolerance[j, r]:
                    count += 1
                else:
                    count = 0
                if count >= steps:
                    run[b, 0], run[b, 1] = k, j
                    break
            if run[b, 0] >= 0:
                break


if compiled.available():
    from numba import njit

    limited = njit(cache=True, error_model="numpy")(limited_py)
    relation_errors = njit(cache=True, error_model="numpy")(relation_errors_py)
else:
    limited = limited_py
    relation_errors = relation_errors_py

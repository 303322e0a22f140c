"""The arithmetic of a reproduction's outcome (:mod:`pbdqp.control.outcome`), written once as
scalar loops: the steps the limits shaped; the errors of the hand relations, at the moments of
agreement, at the end and along the runs of growing error that count as divergence; a context's
distance to the demonstrated box. Each function is plain Python, compiled by numba where it
imports (the compiled form is what every path calls; the plain one is the same code), so a
reproduction's judgement costs microseconds instead of some forty small numpy calls.

This module holds compiled code only (numba's cache of a function is keyed by its file).
"""

from __future__ import annotations

import numpy as np

from ...kinematics import compiled

#: Relative slack of a bound: a joint at 1 − 1e-6 of its bound is at the bound.
AT_BOUND = 1.0 - 1e-6


def limited_py(theta, t, vel, acc, out, seconds):
    """out (N, T − 1) bool: step j of reproduction b moved some joint at its speed bound, |v| ≥
    vel (1 − 1e-6), or sped it up at its acceleration bound, |v| > |v_prev| + 1e-12 and
    |v − v_prev| ≥ acc dt_j (1 − 1e-6), with v = (θ_{j+1} − θ_j) / dt_j, dt_j = t_{j+1} − t_j, and
    v_prev the step before's (0 before the first: from rest); seconds (N,) the time of those steps.
    θ (N, T, n) radians, t (T,) seconds, vel (n,) rad/s and acc (n,) rad/s² (inf: no bound)."""
    N, T, n = theta.shape
    for b in range(N):
        seconds[b] = 0.0
        for j in range(T - 1):
            dt = t[j + 1] - t[j]
            flag = False
            for i in range(n):
                v = (theta[b, j + 1, i] - theta[b, j, i]) / dt
                if abs(v) >= vel[i] * AT_BOUND:
                    flag = True
                    break
                prev = (theta[b, j, i] - theta[b, j - 1, i]) / (t[j] - t[j - 1]) if j > 0 else 0.0
                if abs(v) > abs(prev) + 1e-12 and abs(v - prev) >= acc[i] * dt * AT_BOUND:
                    flag = True
                    break
            out[b, j] = flag
            if flag:
                seconds[b] += dt


def posture_at_py(steps, step):
    """The index of the posture that stands for skill step ``step`` among postures at ``steps``
    (T',) (non-decreasing): the last at it, else the first after it; −1 when none has come to it."""
    at, after = -1, -1
    for j in range(steps.shape[0]):
        if steps[j] == step:
            at = j
        if after < 0 and steps[j] >= step:
            after = j
    return at if at >= 0 else after


def judge_py(x, y, columns, steps, mean, tolerance, keep, run_steps, end, checks, targets, objects, errors, whole, run, last,
             checked):
    """The numbers of :func:`pbdqp.control.outcome.judge` for N reproductions, in one pass.

    Inputs: x (N, T', n_x) the hands in the world and y (N, T', n_y) seen from the frames' origins,
    metres, at the skill steps ``steps`` (T',) (non-decreasing: several postures at one step when the
    phase waited; the last of them stands for the step); columns (3 R,) each relation's coordinates
    in [x, y]; mean (T, R, 3) the relations' learned means and tolerance (T, R) their divergence
    tolerances at every skill step; keep (K,) the relations watched for divergence and end (K, 3)
    their demonstrated end; ``run_steps`` the run that counts as divergence; the C checks (the
    moments, then the placements: :func:`pbdqp.control.agreement.moments`,
    :func:`pbdqp.control.agreement.placements`), each a row of ``checks`` (C, 5) = (relation r,
    step, from-step or −1, hand, in the world 0/1) and its target (C, 3): v_r(step) − target, less
    v_r(from) when there is a from-step (a placement: what the hand carried from the grasp to the
    release), plus the hand's object point at the from-step when in the world; objects (N, T'', 3 H)
    each posture's object point per hand, metres (T'' = T', or 1: the same at every posture).

    Writes errors (N, T', R) = ‖v_r − mean[steps]‖ at every posture; whole (T',) the postures that
    stand for their step (the first ``n`` entries, n returned); run (N, 2) = (k, i): the first
    watched relation keep[k] (in the order of ``keep``) whose error grew over ``run_steps`` whole
    steps in a row while outside its tolerance, the run ending at whole[i + 1]; (−1, −1) when none;
    last (N, K) the watched relations' distance to their demonstrated end at the last posture;
    checked (N, C) each check's distance (metres) at the posture of its step (the last posture at
    the step, else the first after it; NaN when the postures have not come to its steps)."""
    N, T, nx = x.shape[0], x.shape[1], x.shape[2]
    R = columns.shape[0] // 3
    n_whole = 0
    for j in range(T):
        if j == T - 1 or steps[j + 1] != steps[j]:
            whole[n_whole] = j
            n_whole += 1
    for b in range(N):
        for j in range(T):
            k = steps[j]
            for r in range(R):
                s = 0.0
                for c in range(3):
                    col = columns[3 * r + c]
                    d = (x[b, j, col] if col < nx else y[b, j, col - nx]) - mean[k, r, c]
                    s += d * d
                errors[b, j, r] = np.sqrt(s)
        for k in range(keep.shape[0]):
            s = 0.0
            for c in range(3):
                col = columns[3 * keep[k] + c]
                d = (x[b, T - 1, col] if col < nx else y[b, T - 1, col - nx]) - end[k, c]
                s += d * d
            last[b, k] = np.sqrt(s)
        for m in range(checks.shape[0]):
            r, jv, jf, h = checks[m, 0], posture_at(steps, checks[m, 1]), -1, checks[m, 3]
            if checks[m, 2] >= 0:
                jf = posture_at(steps, checks[m, 2])
            if jv < 0 or (checks[m, 2] >= 0 and jf < 0):
                checked[b, m] = np.nan
                continue
            s = 0.0
            for c in range(3):
                col = columns[3 * r + c]
                d = (x[b, jv, col] if col < nx else y[b, jv, col - nx]) - targets[m, c]
                if jf >= 0:
                    d -= x[b, jf, col] if col < nx else y[b, jf, col - nx]
                    if checks[m, 4] != 0:
                        d += objects[b, min(jf, objects.shape[1] - 1), 3 * h + c]
                s += d * d
            checked[b, m] = np.sqrt(s)
        run[b, 0], run[b, 1] = -1, -1
        if n_whole <= run_steps:
            continue
        for k in range(keep.shape[0]):
            r = keep[k]
            count = 0
            for i in range(n_whole - 1):
                j0, j1 = whole[i], whole[i + 1]
                if errors[b, j1, r] - errors[b, j0, r] > 1e-9 and errors[b, j0, r] > tolerance[steps[j0], r]:
                    count += 1
                else:
                    count = 0
                if count >= run_steps:
                    run[b, 0], run[b, 1] = k, i
                    break
            if run[b, 0] >= 0:
                break
    return n_whole


def box_distances_py(points, lo, hi, out):
    """out (B, K) = the distance of the point points[b, 3k:3k + 3] (metres) to the axis-aligned box
    lo[k] ≤ p ≤ hi[k] (lo, hi (K, 3); 0 inside). Returns whether every context's K points are one
    (points[b, 3k:3k + 3] = points[b, :3] for every b and k)."""
    same = True
    for b in range(points.shape[0]):
        for k in range(lo.shape[0]):
            s = 0.0
            for c in range(3):
                v = points[b, 3 * k + c]
                if v != points[b, c]:
                    same = False
                d = lo[k, c] - v if v < lo[k, c] else (v - hi[k, c] if v > hi[k, c] else 0.0)
                s += d * d
            out[b, k] = np.sqrt(s)
    return same


if compiled.available():
    from numba import njit

    posture_at = njit(**compiled.IN_PLACE)(posture_at_py)
    limited = njit(**compiled.IN_PLACE)(limited_py)
    judge = njit(**compiled.IN_PLACE)(judge_py)
    box_distances = njit(**compiled.IN_PLACE)(box_distances_py)
else:
    posture_at, limited, judge, box_distances = posture_at_py, limited_py, judge_py, box_distances_py

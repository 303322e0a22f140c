"""Demonstrations unlike the others, flagged with the measured reason (kept unless dropped).

Each test compares one demonstration with the *median of the others*, and its distance with the
median of everyone's distances, so that one outlier cannot hide another. Each says its evidence in
the task's units (mm, m, s, fraction of the path):

- end point: the hands' last positions; flagged when its distance from the median end of the
  others exceeds :data:`FACTOR` times the median such distance, :data:`END_FLOOR` and
  :data:`END_FRACTION` of the others' median path length (a wrong target lies a good part of the
  task away; real recordings of one reach spread their ends by a fifth of the path: 100 mm where
  the typical distance is 24 mm, on a 0.5 m reach);
- duration: flagged when log-duration lies more than :data:`DURATION_Z` robust standard
  deviations (1.4826 MAD, at least log 1.2) from the others' median (with durations 3.5–5.5 s a
  recording is flagged below about 2.6 s or above 7.6 s): a recording stopped mid-motion (aborted)
  is short. A missing still period at the end is no evidence of that: real recordings often end
  while the arm is still settling, the person stopping the recorder (the rule "no still period at
  its end" flagged 6 of 40 good real recordings and was dropped);
- path: the hands' paths over normalised time; flagged when its mean distance from the others'
  median path exceeds both :data:`PATH_FLOOR` and :data:`FACTOR` times the median such distance.
"""

from __future__ import annotations

import numpy as np

#: metres: an end point or path closer than this to the others is never flagged
END_FLOOR = 0.05
PATH_FLOOR = 0.05
#: how many times the typical distance a flagged demonstration lies from the others
FACTOR = 3.0
#: robust z-score of log-duration beyond which a duration is flagged
DURATION_Z = 3.0
#: the smallest spread of log-durations assumed (recordings differ by 20 % anyway)
DURATION_SCALE_FLOOR = float(np.log(1.2))
#: an end point is flagged only beyond this fraction of the others' median path length too
END_FRACTION = 0.5
#: below this many demonstrations nothing is flagged (no majority to compare with)
MIN_DEMOS = 4


def _leave_one_out(values: np.ndarray) -> np.ndarray:
    """For each k, the distance of values[k] from the median of the others (values (n, ...) flattened to (n, m, 3))."""
    n = len(values)
    out = np.empty(n)
    for k in range(n):
        others = np.median(np.delete(values, k, axis=0), axis=0)
        out[k] = np.linalg.norm(values[k] - others, axis=-1).mean()
    return out


def outliers(names, durations, ends, paths) -> dict:
    """The flagged demonstrations and why.

    Parameters
    ----------
    names : list of str, n file names
    durations : (n,) seconds
    ends : (n, n_hands, 3) the hands' last positions, metres
    paths : (n, S, n_hands, 3) the hand paths at S normalised times, metres

    Returns
    -------
    dict name → list of str (the reasons, e.g. "ends 478 mm from the median end of the others")
    """
    n = len(names)
    flags: dict = {}
    if n < MIN_DEMOS:
        return flags
    durations = np.asarray(durations, float)
    paths = np.asarray(paths, float)
    lengths = np.linalg.norm(np.diff(paths, axis=1), axis=-1).sum(axis=(1, 2))  # metres, the S samples' path, hands summed
    others_length = np.array([np.median(np.delete(lengths, k)) for k in range(n)])
    end_d = _leave_one_out(np.asarray(ends, float))
    typical = float(np.median(end_d))
    for k in np.flatnonzero((end_d > END_FLOOR) & (end_d > FACTOR * typical) & (end_d > END_FRACTION * others_length)):
        flags.setdefault(names[k], []).append(
            f"ends {1e3 * end_d[k]:.0f} mm from the median end of the others (typically {1e3 * typical:.0f} mm, "
            f"{end_d[k] / others_length[k]:.1f}× the length of their path)")
    logd = np.log(durations)
    for k in range(n):
        others = np.delete(logd, k)
        scale = max(1.4826 * float(np.median(np.abs(others - np.median(others)))), DURATION_SCALE_FLOOR)
        if abs(logd[k] - np.median(others)) > DURATION_Z * scale:
            o = np.delete(durations, k)
            flags.setdefault(names[k], []).append(f"{durations[k]:.1f} s where the others last {o.min():.1f}–{o.max():.1f} s")
    path_d = _leave_one_out(paths)
    typical = float(np.median(path_d))
    for k in np.flatnonzero((path_d > PATH_FLOOR) & (path_d > FACTOR * typical)):
        flags.setdefault(names[k], []).append(
            f"its path is {path_d[k] / typical:.1f}× as far from the others as they are from each other "
            f"({1e3 * path_d[k]:.0f} mm vs {1e3 * typical:.0f} mm)")
    return flags

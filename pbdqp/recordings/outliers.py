"""Demonstrations unlike the others, flagged with the measured reason (kept unless dropped).

Every test measures one statistic per recording *against the others* (leave one out, so that one
outlier cannot hide another) and compares it with the same statistic's *typical value over the
task's own recordings* (their median): a flag is a multiple of the task's own spread, with no
distance or duration fitted to one task. Each reason says its evidence in the task's units:

- **end point**: the hands' last positions against the median end of the others; flagged beyond
  :data:`END_FACTOR` times the typical such distance (and :data:`END_FLOOR`). A wrong target, a
  moved end or an attempt stopped partway lies many times the others' scatter away.
- **timing**: the duration and the hand's peak speed, each as a log against the others' median in
  robust standard deviations of the others' (1.4826 MAD, at least :data:`DURATION_SCALE_FLOOR`):
  flagged where either lies beyond :data:`DURATION_Z`, or where both say the same beyond
  :data:`BOTH_Z` (longer and slower, or shorter and faster: one recording played or taught at
  another speed). A recording stopped mid-motion is short; one stretched in time long and slow. The
  peak speed (of the paths resampled at :data:`~pbdqp.recordings.importer.PATH_SAMPLES` times, so
  smoothed over a fiftieth of the motion) varies less between demonstrations of one task than
  their durations do (the person's pace is steadier than the pauses). A missing still period at the
  end is no evidence (real recordings often end while the arm is still settling: that rule flagged
  6 of 40 good real recordings and was dropped).
- **path**: the hands' paths (resampled over normalised time) compared by dynamic time warping
  (:func:`pbdqp.learning.alignment.dtw`, the paper's DTW): the mean distance between the aligned
  points, its median over the others; flagged beyond :data:`PATH_FACTOR` times the typical such
  distance (and :data:`PATH_FLOOR`). DTW takes out the differences of timing that a comparison at
  equal times counts as distance, so what remains is the path's shape: a recording of another task,
  or one that went somewhere else, stands out.

Why these hold on recordings not seen: each threshold is a ratio to the task's own typical value,
so it scales with however much a task's demonstrations vary. Measured on 31 real kinesthetic
recordings of three tasks (a KUKA LWR, benchmarks/recording_outliers.py): the largest ratio of a good
recording was 4.2 for the end (one reach ending 100 mm from the others where the typical is 24 mm)
and 1.8 for the DTW path distance, where a recording of another task lay 2.0–10× away, a moved end
(0.3–0.5 m) 8× or more and an aborted one 15× (end) and 2.8× (path).
"""

from __future__ import annotations

import numpy as np

from ..learning.alignment import dtw

#: metres: an end point or path closer than this to the others is never flagged
END_FLOOR = 0.05
PATH_FLOOR = 0.02
#: an end point is flagged beyond this many times the typical distance of an end from the others'
END_FACTOR = 6.0
#: a path is flagged beyond this many times the typical DTW distance of a path from the others
PATH_FACTOR = 2.0
#: robust z-score of log-duration (or log peak speed) beyond which it is flagged
DURATION_Z = 3.0
#: robust z-scores beyond which a duration and a peak speed that agree (longer and slower) are flagged
BOTH_Z = 2.0
#: the smallest spread of log-durations assumed (recordings differ by 20 % anyway)
DURATION_SCALE_FLOOR = float(np.log(1.2))
#: the Sakoe–Chiba window of the paths' DTW (a fraction of their length)
DTW_WINDOW = 0.2
#: below this many demonstrations nothing is flagged (no majority to compare with)
MIN_DEMOS = 4


def end_distances(ends: np.ndarray) -> np.ndarray:
    """(n,) metres: each recording's hands' mean distance from the median end of the others
    (ends (n, n_hands, 3))."""
    n = len(ends)
    return np.array([np.linalg.norm(ends[k] - np.median(np.delete(ends, k, axis=0), axis=0), axis=-1).mean()
                     for k in range(n)])


def path_distances(paths: np.ndarray) -> np.ndarray:
    """(n,) metres: each recording's median, over the others, of the DTW distance between their
    hand paths (paths (n, S, n_hands, 3)): the mean distance of the points the warping pairs."""
    n = len(paths)
    flat = paths.reshape(n, paths.shape[1], -1)
    D = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            pairs, _ = dtw(flat[i], flat[j], window=DTW_WINDOW)
            a, b = flat[i][pairs[:, 0]].reshape(len(pairs), -1, 3), flat[j][pairs[:, 1]].reshape(len(pairs), -1, 3)
            D[i, j] = D[j, i] = float(np.linalg.norm(a - b, axis=-1).mean())
    return np.array([np.median(np.delete(D[k], k)) for k in range(n)])


def peak_speeds(paths: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """(n,) m/s: each recording's fastest hand's peak speed along its path (paths (n, S, n_hands, 3)
    at S equally spaced fractions of its duration, durations (n,) seconds)."""
    steps = np.linalg.norm(np.diff(paths, axis=1), axis=-1).max(axis=-1)  # (n, S − 1) metres, the fastest hand
    return steps.max(axis=1) * (paths.shape[1] - 1) / np.asarray(durations, float)


def robust_z(values: np.ndarray) -> np.ndarray:
    """(n,) each value against the median of the others, in robust standard deviations of the others
    (1.4826 MAD, at least :data:`DURATION_SCALE_FLOOR`)."""
    out = np.empty(len(values))
    for k in range(len(values)):
        others = np.delete(values, k)
        scale = max(1.4826 * float(np.median(np.abs(others - np.median(others)))), DURATION_SCALE_FLOOR)
        out[k] = (values[k] - np.median(others)) / scale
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
    dict name → list of str (the reasons, each led by its evidence, e.g. "end: 478 mm from the median
    end of the others (typically 24 mm: 19.9×, beyond 6×)")
    """
    n = len(names)
    flags: dict = {}
    if n < MIN_DEMOS:
        return flags
    durations = np.asarray(durations, float)
    end_d = end_distances(np.asarray(ends, float))
    typical = float(np.median(end_d))
    for k in np.flatnonzero((end_d > END_FLOOR) & (end_d > END_FACTOR * typical)):
        flags.setdefault(names[k], []).append(
            f"end: {1e3 * end_d[k]:.0f} mm from the median end of the others (typically {1e3 * typical:.0f} mm: "
            f"{end_d[k] / max(typical, 1e-12):.1f}×, beyond {END_FACTOR:g}×)")
    paths = np.asarray(paths, float)
    peak = peak_speeds(paths, durations)
    z_dur, z_peak = robust_z(np.log(durations)), robust_z(np.log(np.maximum(peak, 1e-9)))
    for k in range(n):
        said = []
        if abs(z_dur[k]) > DURATION_Z or (abs(z_dur[k]) > BOTH_Z and -np.sign(z_dur[k]) * z_peak[k] > BOTH_Z):
            o = np.delete(durations, k)
            said.append(f"{durations[k]:.1f} s where the others last {o.min():.1f}–{o.max():.1f} s "
                        f"({abs(z_dur[k]):.1f} robust standard deviations {'longer' if z_dur[k] > 0 else 'shorter'})")
        if abs(z_peak[k]) > DURATION_Z or (abs(z_peak[k]) > BOTH_Z and -np.sign(z_peak[k]) * z_dur[k] > BOTH_Z):
            o = np.delete(peak, k)
            said.append(f"its hand's peak speed {peak[k]:.2f} m/s where the others reach {o.min():.2f}–{o.max():.2f} m/s "
                        f"({abs(z_peak[k]):.1f} robust standard deviations {'faster' if z_peak[k] > 0 else 'slower'})")
        if said:
            flags.setdefault(names[k], []).append("timing: " + "; ".join(said))
    path_d = path_distances(paths)
    typical = float(np.median(path_d))
    for k in np.flatnonzero((path_d > PATH_FLOOR) & (path_d > PATH_FACTOR * typical)):
        flags.setdefault(names[k], []).append(
            f"path: {path_d[k] / typical:.1f}× as far from the others (DTW) as they typically are from each other "
            f"({1e3 * path_d[k]:.0f} mm vs {1e3 * typical:.0f} mm, beyond {PATH_FACTOR:g}×)")
    return flags

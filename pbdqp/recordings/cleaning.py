"""Still periods at the start and end of a recording, found and trimmed (said, not silent).

A person teaching kinesthetically holds the arm still before and after the motion. The arm is
*still* while its hands stay within a threshold of where they rest at that end and every joint
within another of the posture it holds there (the medians of its first, or last,
``reference_time`` seconds), and no hand opens or closes. The thresholds are the larger of a floor
and the recording's own noise: :data:`HAND_STILL` (1 mm, the drift of an arm a person holds still)
and ``still_distance`` (0.01 rad, the second check: a motion in the joints' null space moves no
hand), raised to :data:`NOISE_FACTOR` times the noise measured in the recording itself — the
robust spread of its second differences (1.4826 MAD / √6 of x_{i+1} − 2 x_i + x_{i−1}: white noise
of that standard deviation, what a smooth motion sampled at hundreds of hertz does not produce), so
a noisy sensor's jitter is never taken for motion. On the real KUKA LWR recordings that noise is
1–3 µm at the hand and 1e-6 rad at the joints (their resolution), so there the floors decide. Judged
by the hands in metres, the slow final approach of a reach is motion, not stillness (a joint
threshold alone, 0.01 rad ≈ 1 cm at the hand, dropped up to 11.5 mm of it on real recordings).
Motion begins where the arm leaves that rest; the onset is taken back to where it was as still as it
rests (a tenth of the thresholds, or :data:`NOISE_FACTOR` times the spread of its first
``reference_time`` seconds or the noise, if more; half the thresholds at most), and ``margin``
seconds before the onset are kept. The same from the end. What was cut is said: the seconds, and how far
the hand moved in them (:attr:`pbdqp.recordings.importer.Imported.cut_travel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .streams import RecordingError

#: radians (metres for prismatic joints): a joint that moves less stays still (0.57°)
STILL_DISTANCE = 0.01
#: metres: a hand that moves less stays still
HAND_STILL = 0.001
#: seconds of stillness kept before the motion's onset and after its end
MARGIN = 0.1
#: seconds over which the resting posture at each end is taken (median)
REFERENCE_TIME = 0.2
#: the shortest motion (seconds, after trimming) that is imported
MIN_DURATION = 0.5
#: the fewest samples a trimmed recording may hold
MIN_SAMPLES = 10
#: a threshold of stillness is at least this many times the recording's own noise
NOISE_FACTOR = 4.0


@dataclass(frozen=True)
class Trim:
    """Where the motion of one recording lies: samples ``start`` to ``stop`` (inclusive) are kept;
    ``still_start`` and ``still_end`` are the seconds cut at each end."""

    start: int
    stop: int
    still_start: float
    still_end: float


def noise(values, groups: int = 1) -> float:
    """The white noise in ``values`` (L, m) as one standard deviation: 1.4826 MAD / √6 of the second
    differences, the largest per coordinate (groups = 1) or of the per-group norms (groups of 3
    coordinates, a hand's position). A smooth motion sampled fast adds next to nothing to it."""
    if len(values) < 3:
        return 0.0
    d2 = values[2:] - 2 * values[1:-1] + values[:-2]
    if groups == 1:
        return float(1.4826 * np.median(np.abs(d2), axis=0).max() / np.sqrt(6))
    per = np.linalg.norm(d2.reshape(len(d2), groups, 3), axis=2)
    return float(1.4826 * np.median(per, axis=0).max() / np.sqrt(6))


def _rest_distance(values, ref_n: int, scale: float, groups: int = 1):
    """(distance (L,), rest): each sample's distance from the resting value (the median of the first
    ref_n samples) in units of ``scale`` — the largest per coordinate (groups = 1) or per group of 3
    coordinates (a hand's position, groups = number of hands) — and how still it rests (the robust
    spread of those distances over the ref_n samples), in the same units."""
    ref = np.median(values[:ref_n], axis=0)
    gap = values - ref
    if groups == 1:
        d = np.abs(gap).max(axis=1)
        rest = 1.4826 * np.median(np.abs(gap[:ref_n]), axis=0).max()
    else:
        per = np.linalg.norm(gap.reshape(len(values), groups, 3), axis=2)
        d = per.max(axis=1)
        rest = 1.4826 * np.median(per[:ref_n], axis=0).max()
    return d / scale, rest / scale


def _noise_units(theta, x, still_distance: float, hand_still: float) -> float:
    """The recording's noise (:func:`noise`) in units of the thresholds: the larger of the joints'
    over ``still_distance`` and the hands' over ``hand_still`` (the same read forwards or backwards)."""
    sigma = noise(theta) / still_distance
    return sigma if x is None else max(sigma, noise(x, x.shape[1] // 3) / hand_still)


def _onset(t, theta, h, still_distance: float, reference_time: float, x=None, hand_still: float = HAND_STILL,
           sigma: float = 0.0) -> int | None:
    """Index of the first sample of motion from the start (None: the arm never moves); ``sigma`` the
    recording's noise in units of the thresholds (:func:`_noise_units`)."""
    ref_n = max(1, int(np.searchsorted(t, t[0] + reference_time)))
    d, rest = _rest_distance(theta, ref_n, still_distance)
    if x is not None:
        dx, rest_x = _rest_distance(x, ref_n, hand_still, x.shape[1] // 3)
        d, rest = np.maximum(d, dx), max(rest, rest_x)
    leave = max(1.0, NOISE_FACTOR * sigma)  # the threshold, in units of the floors: never within the sensor's noise
    leaving = np.flatnonzero(d > leave)
    changing = np.flatnonzero(np.any(h != h[0], axis=1)) if h.size else np.zeros(0, int)
    first = min([int(a[0]) for a in (leaving, changing) if a.size], default=None)
    if first is None:
        return None
    if leaving.size and first == leaving[0]:  # back to where it was as still as it rests (a tenth at least, half at most)
        calm = np.flatnonzero(d[:first] <= min(max(0.1, NOISE_FACTOR * max(rest, sigma)), 0.5 * leave))
        first = int(calm[-1]) + 1 if calm.size else 0
    return first


def find_motion(t, theta, h, where: str, still_distance: float = STILL_DISTANCE, margin: float = MARGIN,
                reference_time: float = REFERENCE_TIME, x=None, hand_still: float = HAND_STILL) -> Trim:
    """The samples to keep of one recording.

    Parameters
    ----------
    t : (L,) seconds, strictly increasing
    theta : (L, n_joints)
    h : (L, n_hands) 0/1
    where : str, the file (for messages)
    x : (L, 3 n_hands) the hands' positions (metres; forward kinematics of theta), or None: the
        joints alone judge stillness
    hand_still : metres, a hand that moves less stays still

    Raises
    ------
    RecordingError
        No motion at all, or a motion shorter than :data:`MIN_DURATION` or :data:`MIN_SAMPLES`.
    """
    if still_distance <= 0 or margin < 0:
        raise ValueError(f"still_distance must be > 0 and margin ≥ 0, got {still_distance} and {margin}")
    sigma = _noise_units(theta, x, still_distance, hand_still)
    begin = _onset(t, theta, h, still_distance, reference_time, x, hand_still, sigma)
    if begin is None:
        raise RecordingError(f"{where}: no motion (every joint stays within {still_distance:g} of its start posture "
                             f"for all {t[-1] - t[0]:.1f} s)")
    rt = t[-1] - t[::-1]
    end = len(t) - 1 - _onset(rt, theta[::-1], h[::-1], still_distance, reference_time,
                              None if x is None else x[::-1], hand_still, sigma)
    start = int(np.searchsorted(t, t[begin] - margin, side="left"))
    stop = int(np.searchsorted(t, t[end] + margin, side="right")) - 1
    start, stop = min(start, begin), max(stop, end)
    duration = t[stop] - t[start]
    if duration < MIN_DURATION or stop - start + 1 < MIN_SAMPLES:
        raise RecordingError(f"{where}: too short: {duration:.2f} s and {stop - start + 1} samples of motion "
                             f"(at least {MIN_DURATION} s and {MIN_SAMPLES} samples are needed)")
    return Trim(start, stop, float(t[start] - t[0]), float(t[-1] - t[stop]))

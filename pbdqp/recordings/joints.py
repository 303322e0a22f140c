"""From a recording's JointState stream to θ in the robot's joint order, on a clean time base.

Joint names are matched onto the robot's joints by name (any order; extra joints ignored; a
recorded name may carry a prefix such as ``arm/`` or ``left_``; ``rename`` maps names that differ
from the URDF's). Times are sorted, repeated stamps keep their last sample, and a NaN or infinite
sample is refused naming the file and the time.
"""

from __future__ import annotations

import numpy as np

from .streams import RecordingError

#: Characters that may join a prefix to a joint's URDF name in a recording (``arm/joint1``, ``left_joint1``).
PREFIX_SEPARATORS = "/_:.-"


def parse_renames(entries) -> dict:
    """``["OLD=NEW", ...]`` → {OLD: NEW} (a ValueError names a malformed entry)."""
    out = {}
    for entry in entries or ():
        old, sep, new = str(entry).partition("=")
        if not sep or not old.strip() or not new.strip():
            raise ValueError(f"a rename is OLD=NEW (a recorded joint name and the URDF's), got {entry!r}")
        out[old.strip()] = new.strip()
    return out


def column_of(name: str, recorded: list, renames: dict, where: str) -> int | None:
    """The column of the recorded joint names that holds joint ``name`` (after ``renames``): the
    exact name, else the one name that ends with it after a prefix separator; None when absent.

    Raises
    ------
    RecordingError
        Several recorded names would match ``name``.
    """
    names = [renames.get(n, n) for n in recorded]
    if name in names:
        return names.index(name)
    candidates = [k for k, n in enumerate(names) if n.endswith(name) and n[-len(name) - 1] in PREFIX_SEPARATORS]
    if len(candidates) > 1:
        raise RecordingError(f"{where}: joint {name!r} matches several recorded names "
                             f"{[recorded[k] for k in candidates]}; use --rename OLD={name}")
    return candidates[0] if candidates else None


def joint_columns(joints: list, recorded: list, renames: dict, where: str) -> np.ndarray:
    """The column of each robot joint in the recorded names (see :func:`column_of`).

    Raises
    ------
    RecordingError
        A joint the recording lacks: the message names it and lists what the recording has.
    """
    cols = []
    for j in joints:
        k = column_of(j, recorded, renames, where)
        if k is None:
            raise RecordingError(f"{where}: the robot's joint {j!r} is not in the recording, which has {list(recorded)} "
                                 "(--rename OLD=NEW maps a recorded name onto the URDF's)")
        cols.append(k)
    return np.array(cols, dtype=int)


def clean_time(t, values, where: str, what: str = "sample") -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Sorted, strictly increasing times and their samples, with what was done said in notes.

    Parameters
    ----------
    t : (L,) seconds
    values : (L, m)
    where : str, the file (for messages)

    Returns
    -------
    t : (L',) strictly increasing seconds; values (L', m); notes : list of str

    Raises
    ------
    RecordingError
        A NaN or infinite time or value (named with its time), or no samples.
    """
    t = np.asarray(t, float)
    values = np.asarray(values, float).reshape(len(t), -1)
    if len(t) == 0:
        raise RecordingError(f"{where}: the recording holds no {what}")
    bad_t = ~np.isfinite(t)
    if bad_t.any():
        raise RecordingError(f"{where}: {what} {int(np.flatnonzero(bad_t)[0])} has a NaN or infinite time stamp")
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise RecordingError(f"{where}: a NaN or infinite {what} at t = {t[k] - t.min():.3f} s "
                             f"({int(bad.sum())} such samples)")
    notes = []
    if np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        notes.append(f"{int(np.sum(np.diff(t) < 0))} out-of-order stamps sorted")
        t, values = t[order], values[order]
    repeated = np.flatnonzero(np.diff(t) == 0)
    if repeated.size:
        keep = np.ones(len(t), bool)
        keep[repeated] = False  # of equal stamps the last sample stays
        notes.append(f"{repeated.size} repeated stamps dropped")
        t, values = t[keep], values[keep]
    if len(t) > 2:
        dt = np.diff(t)
        gap = float(dt.max())
        if gap > 10 * float(np.median(dt)) and gap > 0.05:
            notes.append(f"a gap of {gap:.2f} s (interpolated)")
    return t, values, notes

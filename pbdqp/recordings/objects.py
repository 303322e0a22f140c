"""The object of each demonstration (o of eq. 1), from what the recording holds.

An object is given per hand (or once for every hand) as:

- ``end``: the hand's last position — a reaching demonstration converges on its target;
- ``start``: the hand's first position;
- a ``geometry_msgs/PoseStamped`` or ``TransformStamped`` topic, or a tf frame (``tf:FRAME``, or
  FRAME when no topic has that name): its position at the moment the hand closes, or at the start
  when it never closes. A tf frame is composed up the tree to its root, which is taken to be the
  robot's base frame (as a topic's positions are);
- a fixed position ``(x, y, z)``, metres.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .joints import clean_time
from .streams import POSITION_TYPES, TF_MESSAGE, RecordingError, listing

END, START = "end", "start"


def needed_topics(spec, topics: dict) -> set:
    """The topics an object spec reads (a ValueError-like RecordingError for a missing one)."""
    if not isinstance(spec, str) or spec in (END, START):
        return set()
    if topics.get(spec) in POSITION_TYPES:
        return {spec}
    if spec in topics:
        raise RecordingError(f"the object topic {spec} is a {topics[spec]}, not a PoseStamped or TransformStamped")
    tf = [t for t, m in topics.items() if m == TF_MESSAGE]
    if spec.startswith("tf:") or (tf and not spec.startswith("/")):
        if not tf:
            raise RecordingError(f"the object is the tf frame {spec.removeprefix('tf:')!r} but the recording has no "
                                 f"tf topic; its topics: {listing(topics)}")
        return set(tf)
    raise RecordingError(f"the object topic {spec} is not in the recording; its topics: {listing(topics)}")


def _at(stream, when: float, where: str) -> np.ndarray:
    """(7,) the last sample of ``stream`` at or before ``when`` (its first before it)."""
    t, v, _ = clean_time(stream.t, stream.values, where, "pose")
    k = int(np.clip(np.searchsorted(t, when, side="right") - 1, 0, len(t) - 1))
    return v[k]


def _pose(sample) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(sample[3:7]).as_matrix()
    T[:3, 3] = sample[:3]
    return T


def tf_position(recording, frame: str, when: float) -> np.ndarray:
    """(3,) the position of tf frame ``frame`` in the root of its tree at time ``when``, metres."""
    where = recording.name
    T, seen, name = np.eye(4), set(), frame
    key = "tf:" + name
    if key not in recording.streams:
        frames = sorted(k[3:] for k in recording.streams if k.startswith("tf:"))
        raise RecordingError(f"{where}: the tf frame {frame!r} is not in the recording; its tf frames: {frames}")
    while key in recording.streams and name not in seen:
        seen.add(name)
        stream = recording.streams[key]
        T = _pose(_at(stream, when, where)) @ T
        name = stream.frame
        key = "tf:" + name
    return T[:3, 3]


def object_point(spec, recording, when: float, hand_path: np.ndarray) -> np.ndarray:
    """(3,) one hand's object point for one recording.

    Parameters
    ----------
    spec : "end", "start", a topic, a tf frame, or (3,) metres
    recording : Recording
    when : seconds, the moment the hand closes (or the start of the kept motion)
    hand_path : (L, 3) the hand's positions over the kept motion
    """
    if not isinstance(spec, str):
        return np.asarray(spec, float)
    if spec == END:
        return hand_path[-1].copy()
    if spec == START:
        return hand_path[0].copy()
    if spec in recording.streams and spec in recording.topics and recording.topics[spec] in POSITION_TYPES:
        stream = recording.streams[spec]
        if len(stream.t) == 0:
            raise RecordingError(f"{recording.name}: the object topic {spec} holds no message")
        return _at(stream, when, recording.name)[:3]
    return tf_position(recording, spec.removeprefix("tf:"), when)

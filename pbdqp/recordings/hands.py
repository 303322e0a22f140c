"""The hand state h (closed 1, open 0) of a recording, from a gripper signal.

A gripper is given as ``NAME``, ``NAME<THRESHOLD`` or ``NAME>THRESHOLD``: NAME is a ``std_msgs/Bool``
topic (closed when true), a ``std_msgs/Float64`` topic (closed above 0.5 unless a threshold says
otherwise) or a finger joint of the JointState (closed when its width is below, or above, the
threshold, which a finger joint needs). No gripper: the hand never closes (pure reaching).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .joints import clean_time, column_of
from .streams import BOOL, FLOAT64, RecordingError, listing

_SPEC = re.compile(r"^\s*([^<>]+?)\s*(?:([<>])\s*([-+0-9.eE]+))?\s*$")


@dataclass(frozen=True)
class Gripper:
    """One hand's gripper signal: ``name`` (topic or joint), ``below`` (closed when the value is
    below ``threshold``; else above it), ``threshold`` (None: the signal's own default)."""

    name: str
    below: bool = False
    threshold: float | None = None

    @classmethod
    def parse(cls, spec: str) -> "Gripper":
        """Read ``NAME``, ``NAME<THRESHOLD`` or ``NAME>THRESHOLD`` (a ValueError names a malformed spec)."""
        m = _SPEC.match(str(spec))
        if not m:
            raise ValueError(f"a gripper is NAME, NAME<THRESHOLD or NAME>THRESHOLD (a topic or a finger joint), got {spec!r}")
        name, op, value = m.groups()
        try:
            threshold = None if op is None else float(value)
        except ValueError:
            raise ValueError(f"gripper {spec!r}: the threshold {value!r} is not a number") from None
        return cls(name, op == "<", threshold)

    def topic(self, topics: dict) -> str | None:
        """The topic this gripper reads, or None when it is a finger joint of the JointState."""
        return self.name if topics.get(self.name) in (BOOL, FLOAT64) else None

    def closed(self, recording, joint_topic: str, t: np.ndarray, renames: dict) -> np.ndarray:
        """(L,) 0/1 at the joint-state times ``t``: the last gripper sample at or before each time
        (the first before the gripper's first sample)."""
        where = recording.name
        topic = self.topic(recording.topics)
        if topic is not None:
            stream = recording.streams[topic]
            ts, v, _ = clean_time(stream.t, stream.values, where, f"sample of {topic}")
            v = v[:, 0]
            threshold = 0.5 if self.threshold is None else self.threshold
        else:
            js = recording.streams[joint_topic]
            k = column_of(self.name, js.names, renames, where)
            if k is None:
                raise RecordingError(f"{where}: the gripper {self.name!r} is neither a Bool or Float64 topic "
                                     f"(the recording has {listing(recording.topics)}) nor a joint of "
                                     f"{joint_topic} ({list(js.names)})")
            if self.threshold is None:
                raise RecordingError(f"{where}: the gripper is the finger joint {self.name!r}: give its width threshold, "
                                     f"e.g. {self.name}<0.02 (closed below 2 cm)")
            ts, v, _ = clean_time(js.t, js.values[:, [k]], where)
            v, threshold = v[:, 0], self.threshold
        if topic is not None and recording.topics[topic] == BOOL and self.threshold is None:
            state = v > 0.5
        else:
            state = v < threshold if self.below else v > threshold
        idx = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 1)
        return state[idx].astype(float)



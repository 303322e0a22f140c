"""What a recording file holds once read: its topics and, for the topics asked for, time series.

Every reader (:mod:`pbdqp.recordings.readers`) returns a :class:`Recording`; nothing after the
readers knows which file format it came from. Times are seconds (float64) on the recording's own
clock: a message's header stamp when it is set, the time the recorder received it otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: The message types that the importer understands, by their ROS 2 names (rosbags names ROS 1
#: types the same way).
JOINT_STATE = "sensor_msgs/msg/JointState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
BOOL = "std_msgs/msg/Bool"
FLOAT64 = "std_msgs/msg/Float64"
POSITION_TYPES = (POSE_STAMPED, TRANSFORM_STAMPED)
SIGNAL_TYPES = (BOOL, FLOAT64)
KNOWN_TYPES = (JOINT_STATE, POSE_STAMPED, TRANSFORM_STAMPED, TF_MESSAGE, BOOL, FLOAT64)


class RecordingError(ValueError):
    """A recording that cannot be imported; the message names the file and the problem."""


@dataclass
class Stream:
    """One topic's samples, in the order they were recorded.

    Attributes
    ----------
    msgtype : str
        The message type (ROS 2 naming, e.g. ``sensor_msgs/msg/JointState``).
    t : (L,) seconds
        Header stamp where set, else receive time; from the recording's earliest stamp.
    values : (L, m)
        JointState: positions (radians or metres) in the order of ``names``; PoseStamped and
        TransformStamped: the position (x, y, z), metres, then the quaternion (x, y, z, w);
        Bool and Float64: the value.
    names : list of str
        The joint names of a JointState topic (in the order of ``values``' columns); empty otherwise.
    frame : str
        The header's frame_id (the parent frame of a pose or transform); "" when absent.
    """

    msgtype: str
    t: np.ndarray
    values: np.ndarray
    names: list = field(default_factory=list)
    frame: str = ""


@dataclass
class Recording:
    """One demonstration file as read.

    Attributes
    ----------
    path : Path
    format : str
        The reader that read it (``"rosbag1"``, ``"rosbag2"``, ``"mcap"``, ``"csv"``).
    topics : dict topic → message type
        Every topic in the file (a CSV file has one, ``"csv"``, of JointState).
    streams : dict topic → Stream
        The topics that were asked for. The transforms of ``/tf`` and ``/tf_static`` are kept as
        one stream per child frame under ``"tf:CHILD"``, with ``frame`` its parent.
    """

    path: Path
    format: str
    topics: dict
    streams: dict

    @property
    def name(self) -> str:
        """The file's name, as the importer's messages and tables say it."""
        return self.path.name


def listing(topics: dict) -> str:
    """``topic (type), ...``: how messages list a recording's topics."""
    return ", ".join(f"{t} ({m})" for t, m in sorted(topics.items())) or "no topics"


def stamp_ns(header_stamp, receive_ns: int) -> int:
    """Nanoseconds of a message: its header stamp (``sec``, ``nanosec``) when set, else the receive time."""
    if header_stamp is not None and (header_stamp.sec or header_stamp.nanosec):
        return int(header_stamp.sec) * 1_000_000_000 + int(header_stamp.nanosec)
    return int(receive_ns)


def collect(messages, deserialize, topics: dict, wanted) -> dict:
    """The streams of a bag: ``messages`` yields (topic, msgtype, receive time ns, raw bytes);
    ``deserialize(raw, msgtype)`` gives the message; only topics in ``wanted`` are deserialized.

    This is the one place where ROS messages become arrays, for every bag format.
    """
    rows: dict = {}
    for topic, msgtype, receive_ns, raw in messages:
        if topic not in wanted:
            continue
        msg = deserialize(raw, msgtype)
        if msgtype == TF_MESSAGE:
            for tr in msg.transforms:
                key = "tf:" + tr.child_frame_id.lstrip("/")
                t = stamp_ns(tr.header.stamp, receive_ns)
                tl, q = tr.transform.translation, tr.transform.rotation
                rows.setdefault(key, (TRANSFORM_STAMPED, tr.header.frame_id.lstrip("/"), None, []))[3].append(
                    (t, (tl.x, tl.y, tl.z, q.x, q.y, q.z, q.w)))
            continue
        header = getattr(msg, "header", None)
        t = stamp_ns(None if header is None else header.stamp, receive_ns)
        frame = "" if header is None else header.frame_id
        if msgtype == JOINT_STATE:
            names = list(msg.name)
            entry = rows.setdefault(topic, (msgtype, frame, names, []))
            if names != entry[2]:
                raise RecordingError(f"topic {topic}: the joint names change within the recording "
                                     f"({entry[2]} then {names})")
            position = np.asarray(msg.position, float)
            if position.shape != (len(names),):
                raise RecordingError(f"topic {topic}: a JointState (stamp {t} ns) has {position.size} positions "
                                     f"for {len(names)} names")
            entry[3].append((t, position))
        elif msgtype == POSE_STAMPED:
            p, q = msg.pose.position, msg.pose.orientation
            rows.setdefault(topic, (msgtype, frame, None, []))[3].append((t, (p.x, p.y, p.z, q.x, q.y, q.z, q.w)))
        elif msgtype == TRANSFORM_STAMPED:
            tl, q = msg.transform.translation, msg.transform.rotation
            rows.setdefault(topic, (msgtype, frame, None, []))[3].append((t, (tl.x, tl.y, tl.z, q.x, q.y, q.z, q.w)))
        elif msgtype in SIGNAL_TYPES:
            rows.setdefault(topic, (msgtype, frame, None, []))[3].append((t, (float(msg.data),)))
    streams = {}
    origin = min((s[0] for _, _, _, samples in rows.values() for s in samples), default=0)
    for key, (msgtype, frame, names, samples) in rows.items():
        # integer nanoseconds until the common origin is taken away: epoch seconds in float64
        # would lose 0.2 µs
        t = 1e-9 * (np.array([s[0] for s in samples], dtype=np.int64) - origin)
        values = np.array([s[1] for s in samples], float).reshape(len(samples), -1)
        streams[key] = Stream(msgtype, t, values, names or [], frame)
    for topic in wanted:
        if topic in topics and topic not in streams and topics[topic] != TF_MESSAGE:
            streams[topic] = Stream(topics[topic], np.zeros(0), np.zeros((0, 0)), [], "")
    return streams

"""Recordings written with rosbags' own writers (ROS 1 bags, ROS 2 bags with sqlite3 or MCAP
storage, plain MCAP files) or as CSV: how tests and examples make recordings, and a way to export.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

#: ns added to the times given (seconds from 0) so that stamps look like a real clock's
EPOCH_NS = 1_700_000_000 * 1_000_000_000
FORMATS = ("rosbag1", "rosbag2", "rosbag2-mcap", "mcap", "csv")


def _format_of(path: Path, fmt: str | None) -> str:
    if fmt is not None:
        if fmt not in FORMATS:
            raise ValueError(f"unknown recording format {fmt!r}; known: {', '.join(FORMATS)}")
        return fmt
    return {".bag": "rosbag1", ".mcap": "mcap", ".csv": "csv"}.get(path.suffix.lower(), "rosbag2")


def _ns(t) -> np.ndarray:
    return EPOCH_NS + np.round(np.asarray(t, float) * 1e9).astype(np.int64)


def write_recording(path, t, positions, names, *, format: str | None = None, topic: str = "/joint_states",
                    header_stamps: bool = True, receive_delay: float = 0.0, signals: dict | None = None,
                    poses: dict | None = None, tf: dict | None = None) -> Path:
    """Write one demonstration.

    Parameters
    ----------
    path : str or Path
        ``.bag`` (ROS 1), ``.mcap`` (a plain MCAP file), ``.csv``, or a folder name (a ROS 2 bag).
    t : (L,) seconds from 0
    positions : (L, m) joint positions (radians, metres)
    names : m joint names (the CSV's column names)
    format : one of :data:`FORMATS`, optional (default from the suffix; ``rosbag2-mcap`` is a bag
        folder with MCAP storage)
    topic : the JointState topic
    header_stamps : bool
        Stamp the headers with ``t`` (False: zero stamps, only the receive time).
    receive_delay : float, seconds
        Receive time = t + delay (a recorder's latency); joint states are received in the order
        given (the largest stamp so far), so that out-of-order header stamps stay out of order.
    signals : dict topic → (t (K,), values (K,), "bool" or "float64"), optional
    poses : dict topic → (t (K,), (K, 3) positions or (K, 7) position and quaternion (x, y, z, w)), optional
        Written as ``geometry_msgs/PoseStamped`` in frame ``base``.
    tf : dict child → (parent, t (K,), (K, 3) or (K, 7)), optional, written on ``/tf``

    Returns
    -------
    Path written.
    """
    path = Path(path)
    fmt = _format_of(path, format)
    t = np.asarray(t, float)
    positions = np.asarray(positions, float).reshape(len(t), -1)
    names = list(names)
    if positions.shape[1] != len(names):
        raise ValueError(f"positions have {positions.shape[1]} columns for {len(names)} names")
    if path.exists():
        raise FileExistsError(f"{path} exists already")
    if fmt == "csv":
        if signals or poses or tf:
            raise ValueError("a CSV recording holds only the time and joint columns; signals, poses and tf need a bag")
        header = ",".join(["time"] + names)
        np.savetxt(path, np.column_stack([t, positions]), delimiter=",", header=header, comments="", fmt="%.17g")
        return path
    if fmt == "mcap":  # a ROS 2 bag with MCAP storage, its one .mcap file taken out of the folder
        with tempfile.TemporaryDirectory() as tmp:
            bag = Path(tmp) / "bag"
            _write_bag(bag, "rosbag2-mcap", t, positions, names, topic, header_stamps, receive_delay, signals, poses, tf)
            shutil.move(str(next(bag.glob("*.mcap"))), path)
        return path
    _write_bag(path, fmt, t, positions, names, topic, header_stamps, receive_delay, signals, poses, tf)
    return path


def _write_bag(path, fmt, t, positions, names, topic, header_stamps, receive_delay, signals, poses, tf):
    from rosbags.typesys import Stores, get_typestore

    ros1 = fmt == "rosbag1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if "tf2_msgs/msg/TFMessage" not in store.types:  # ROS 1's store lacks it: its one-line definition
        from rosbags.typesys import get_types_from_msg
        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]

    def header(ns, frame=""):
        stamp = Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))
        return Header(seq=0, stamp=stamp, frame_id=frame) if ros1 else Header(stamp=stamp, frame_id=frame)

    zero = Time(sec=0, nanosec=0)
    delay = int(round(receive_delay * 1e9))

    def pose_fields(v):
        v = np.asarray(v, float)
        q = v[3:7] if v.size == 7 else np.array([0.0, 0.0, 0.0, 1.0])
        return v[:3], q

    messages = []  # (receive ns, topic, msgtype, message)
    JS = T["sensor_msgs/msg/JointState"]
    stamps = _ns(t)
    received = np.maximum.accumulate(stamps)  # written in the order given, whatever the header stamps say
    for ns, rx, p in zip(stamps, received, positions):
        h = header(ns) if header_stamps else (Header(seq=0, stamp=zero, frame_id="") if ros1 else Header(stamp=zero, frame_id=""))
        messages.append((int(rx) + delay, topic, JS.__msgtype__,
                         JS(header=h, name=names, position=p.copy(), velocity=np.zeros(0), effort=np.zeros(0))))
    for name, (ts, values, kind) in (signals or {}).items():
        typ = {"bool": "std_msgs/msg/Bool", "float64": "std_msgs/msg/Float64"}[kind]
        M = T[typ]
        for ns, v in zip(_ns(ts), np.asarray(values)):
            messages.append((int(ns) + delay, name, typ, M(data=bool(v) if kind == "bool" else float(v))))
    P, Point, Quat = T["geometry_msgs/msg/PoseStamped"], T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    Pose = T["geometry_msgs/msg/Pose"]
    for name, (ts, values) in (poses or {}).items():
        for ns, v in zip(_ns(ts), np.asarray(values, float)):
            p, q = pose_fields(v)
            msg = P(header=header(ns, "base"), pose=Pose(position=Point(x=p[0], y=p[1], z=p[2]),
                                                        orientation=Quat(x=q[0], y=q[1], z=q[2], w=q[3])))
            messages.append((int(ns) + delay, name, P.__msgtype__, msg))
    TF, TS = T["tf2_msgs/msg/TFMessage"], T["geometry_msgs/msg/TransformStamped"]
    Tr, V3 = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/Vector3"]
    for child, (parent, ts, values) in (tf or {}).items():
        for ns, v in zip(_ns(ts), np.asarray(values, float)):
            p, q = pose_fields(v)
            tr = TS(header=header(ns, parent), child_frame_id=child,
                    transform=Tr(translation=V3(x=p[0], y=p[1], z=p[2]), rotation=Quat(x=q[0], y=q[1], z=q[2], w=q[3])))
            messages.append((int(ns) + delay, "/tf", TF.__msgtype__, TF(transforms=[tr])))
    messages.sort(key=lambda m: m[0])  # stable: equal receive times keep their order
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    if ros1:
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        plugin = StoragePlugin.MCAP if fmt == "rosbag2-mcap" else StoragePlugin.SQLITE3
        writer = Writer(path, version=9, storage_plugin=plugin)
    with writer:
        connections = {}
        for _, name, typ, _ in messages:
            if name not in connections:
                connections[name] = writer.add_connection(name, typ, typestore=store)
        for ns, name, typ, msg in messages:
            writer.write(connections[name], ns, serialize(msg, typ))

"""The contract every reader keeps, and the rosbags path that the bag readers share.

A reader is a module with ``NAME`` (its format), ``accepts(path) -> bool`` (whether it reads this
file or folder) and ``read(path, select) -> Recording``: ``select(topics)`` is given the file's
topic table (topic → message type) before any message is read and returns the topics to read (or
raises a :class:`~pbdqp.recordings.streams.RecordingError`, e.g. for a missing topic); the
reader returns the :class:`~pbdqp.recordings.streams.Recording`. Errors of the file itself
(empty, truncated, not a bag) are a RecordingError naming the file.
"""

from __future__ import annotations

from pathlib import Path

from ..streams import TF_MESSAGE, Recording, RecordingError, collect


def wanted_topics(select, topics: dict) -> set:
    """The topics ``select`` asks for, with /tf_static beside /tf (static transforms complete the tree)."""
    wanted = set(select(dict(topics)))
    if any(topics.get(t) == TF_MESSAGE for t in wanted):
        wanted |= {t for t, m in topics.items() if m == TF_MESSAGE}
    return wanted


def read_bags(path: Path, fmt: str, select, typestore_name: str) -> Recording:
    """Read a ROS 1 bag file or a ROS 2 bag folder with rosbags' ``AnyReader``."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    try:
        reader = AnyReader([Path(path)], default_typestore=get_typestore(getattr(Stores, typestore_name)))
        reader.open()
    except Exception as exc:  # rosbags' own errors: not a bag, truncated, unreadable
        raise RecordingError(f"{Path(path).name}: cannot read it as a {fmt} recording ({describe(exc)})") from None
    try:
        topics = {name: info.msgtype for name, info in reader.topics.items()}
        wanted = wanted_topics(select, topics)
        connections = [c for c in reader.connections if c.topic in wanted]
        streams = collect_from(path, reader.messages, connections, reader.deserialize, topics, wanted)
    finally:
        reader.close()
    return Recording(Path(path), fmt, topics, streams)


def collect_from(path, messages, connections, deserialize, topics: dict, wanted: set) -> dict:
    """:func:`~pbdqp.recordings.streams.collect` over a rosbags reader's ``messages(connections)``
    (none read when no connection is wanted), its errors named with the file."""
    def rows():
        if not connections:
            return
        for con, receive_ns, raw in messages(connections):
            yield con.topic, con.msgtype, receive_ns, raw

    try:
        return collect(rows(), deserialize, topics, wanted)
    except RecordingError as exc:
        raise RecordingError(f"{Path(path).name}: {exc}") from None
    except Exception as exc:
        raise RecordingError(f"{Path(path).name}: cannot read its messages ({describe(exc)})") from None


def describe(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__

"""Plain ``.mcap`` files (ROS 2 profile) without a bag folder around them: rosbags' MCAP storage
reader, messages deserialized with the type definitions the file carries (ROS 2 Humble's standard
types when it carries none)."""

from __future__ import annotations

from pathlib import Path

from ..streams import Recording, RecordingError
from .base import collect_from, describe, wanted_topics

NAME = "mcap"


def accepts(path: Path) -> bool:
    """A file ending in ``.mcap``."""
    return path.is_file() and path.suffix == ".mcap"


def _typestore(connections):
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for con in connections:
        if con.msgdef.format == MessageDefinitionFormat.MSG:
            types.update(get_types_from_msg(con.msgdef.data, con.msgtype))
        elif con.msgdef.format == MessageDefinitionFormat.IDL:
            types.update(get_types_from_idl(con.msgdef.data))
    store.register({k: v for k, v in types.items() if k not in store.fielddefs})
    return store


def read(path: Path, select) -> Recording:
    """The recording of a plain MCAP file (see :mod:`pbdqp.recordings.readers.base`)."""
    from rosbags.rosbag2.storage_mcap import McapReader

    storage = McapReader(Path(path))
    try:
        storage.open()
    except Exception as exc:
        raise RecordingError(f"{Path(path).name}: cannot read it as an MCAP recording ({describe(exc)})") from None
    try:
        topics = {c.topic: c.msgtype for c in storage.connections}
        wanted = wanted_topics(select, topics)
        connections = [c for c in storage.connections if c.topic in wanted]
        store = _typestore(connections)
        streams = collect_from(path, storage.messages, connections, store.deserialize_cdr, topics, wanted)
    finally:
        storage.close()
    return Recording(Path(path), NAME, topics, streams)

"""Readers of recorded demonstrations, one module per format family, all with one signature
(:mod:`pbdqp.recordings.readers.base`), registered in :data:`READERS` like the QP backends."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from ..streams import Recording, RecordingError
from . import csv_, mcap_, rosbag1_, rosbag2_

#: The readers, by format name, in the order they are tried.
READERS = {m.NAME: m for m in (rosbag1_, rosbag2_, mcap_, csv_)}


def reader_for(path) -> ModuleType:
    """The reader module that reads ``path`` (a file or a ROS 2 bag folder).

    Raises
    ------
    RecordingError
        No reader accepts it (the message lists the formats) or the path does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no such file or folder")
    for reader in READERS.values():
        if reader.accepts(path):
            return reader
    raise RecordingError(f"{path.name}: not a recording pbdqp reads (ROS 1 .bag, a ROS 2 bag folder with "
                         "metadata.yaml, .mcap or .csv)")


def read(path, select=None) -> Recording:
    """Read one recording; ``select(topics) -> topics to read`` (default: every topic of a known type)."""
    from ..streams import KNOWN_TYPES

    path = Path(path)
    select = select or (lambda topics: {t for t, m in topics.items() if m in KNOWN_TYPES})
    return reader_for(path).read(path, select)


def expand(paths) -> list[Path]:
    """The recordings named by ``paths``: files and ROS 2 bag folders as given, and for any other
    folder every recording inside it (sorted by name; not recursive beyond bag folders). A path
    that does not exist is refused here, before anything is read."""
    out = []
    for p in map(Path, paths):
        if not p.exists():
            raise RecordingError(f"{p}: no such file or folder")
        if p.is_dir() and not rosbag2_.accepts(p):
            inside = sorted(q for q in p.iterdir() if any(r.accepts(q) for r in READERS.values()))
            if not inside:
                raise RecordingError(f"{p}: the folder holds no recording (.bag, .mcap, .csv or ROS 2 bag folders)")
            out += inside
        else:
            out.append(p)
    return out


__all__ = ["READERS", "reader_for", "read", "expand"]

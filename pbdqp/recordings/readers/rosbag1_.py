"""ROS 1 ``.bag`` files (rosbags' reader)."""

from __future__ import annotations

from pathlib import Path

from .base import read_bags

NAME = "rosbag1"


def accepts(path: Path) -> bool:
    """A file ending in ``.bag``."""
    return path.is_file() and path.suffix == ".bag"


def read(path: Path, select):
    """The recording of a ROS 1 bag (see :mod:`pbdqp.recordings.readers.base`)."""
    return read_bags(path, NAME, select, "ROS1_NOETIC")

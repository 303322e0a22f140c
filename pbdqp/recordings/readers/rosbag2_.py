"""ROS 2 bag folders (``metadata.yaml`` beside ``.db3`` or ``.mcap`` storage; rosbags' reader)."""

from __future__ import annotations

from pathlib import Path

from .base import read_bags

NAME = "rosbag2"


def accepts(path: Path) -> bool:
    """A folder holding ``metadata.yaml``."""
    return path.is_dir() and (path / "metadata.yaml").is_file()


def read(path: Path, select):
    """The recording of a ROS 2 bag folder (see :mod:`pbdqp.recordings.readers.base`)."""
    return read_bags(path, NAME, select, "ROS2_HUMBLE")

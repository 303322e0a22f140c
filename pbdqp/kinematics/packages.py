"""``package://`` URIs of URDF files (ROS convention): where a package's folder is found.

A URI ``package://pkg/path`` names ``<dir>/pkg/path`` for the first folder ``<dir>`` that holds
``pkg``, searched in this order: the ``package_dirs`` given (the folders that *hold* package
folders), then every entry of ``ROS_PACKAGE_PATH``, then the share folder of an installed
example-robot-data (``.../site-packages/cmeel.prefix/share``, where its URIs
``package://example-robot-data/robots/...`` point).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

PREFIX = "package://"


def installed_share_dirs() -> list[Path]:
    """The ``cmeel.prefix/share`` folders of the installed Python packages (example-robot-data's home)."""
    out = []
    for entry in sys.path:
        share = Path(entry) / "cmeel.prefix" / "share"
        if share.is_dir() and share not in out:
            out.append(share)
    return out


def search_dirs(package_dirs=()) -> list[Path]:
    """The folders searched for package folders, in order (module docstring)."""
    dirs = [Path(d) for d in (package_dirs or ())]
    dirs += [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs += installed_share_dirs()
    return dirs


def resolve(uri: str, package_dirs=()) -> Path:
    """The file a ``package://pkg/path`` URI (or a plain path) names.

    Raises
    ------
    FileNotFoundError
        No searched folder holds the file; the message lists the folders searched.
    """
    if not str(uri).startswith(PREFIX):
        return Path(uri)
    rest = str(uri)[len(PREFIX):]
    dirs = search_dirs(package_dirs)
    for d in dirs:
        candidate = d / rest
        if candidate.exists():
            return candidate
    searched = ", ".join(str(d) for d in dirs) or "none (give package_dirs, set ROS_PACKAGE_PATH, or pip install example-robot-data)"
    raise FileNotFoundError(f"{uri} not found; folders searched: {searched}")

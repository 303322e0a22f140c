"""Locate the data that ships with pbdqp (robot descriptions and task folders).

In a source checkout the data lives in ``robots/`` and ``tasks/`` at the top of the repository;
an installed wheel carries the same folders inside the package as ``pbdqp/_data/``.
Nothing here depends on the current working directory.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent.parent


def data_dir(name: str) -> Path:
    """Return the folder ``name`` (``"robots"`` or ``"tasks"``) of the installed or checked-out package.

    Raises
    ------
    FileNotFoundError
        If neither the wheel location nor the source-checkout location exists.
    """
    for candidate in (_PACKAGE / "_data" / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"pbdqp data folder {name!r} not found next to {_PACKAGE}")


def robot_path(filename: str = "hoap2.urdf") -> Path:
    """Path of a robot description shipped in ``robots/``."""
    path = data_dir("robots") / filename
    if not path.is_file():
        raise FileNotFoundError(f"robot description {filename!r} not found in {path.parent}")
    return path

"""Plain ``.npz`` files with a JSON metadata string: atomic saves, no pickle, versioned formats."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from .files import atomic_write

META_KEY = "__meta__"


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def save_npz(path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write ``arrays`` and ``meta`` (JSON) to ``path`` atomically: a temporary file, then a rename.

    An interrupted save never destroys an existing file at ``path``.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in payload.items():
        if v.dtype == object:
            raise ValueError(f"array {k!r} has dtype object and cannot be saved without pickle")
    try:
        payload[META_KEY] = np.array(json.dumps(meta, sort_keys=True, default=_json_default))
    except TypeError as exc:
        raise ValueError(f"metadata must be JSON-serialisable: {exc}") from None
    with atomic_write(path, binary=True) as fh:
        np.savez(fh, **payload)
    return path


def load_npz(path, kind: str, version: int) -> tuple[dict[str, np.ndarray], dict]:
    """Read a file written by :func:`save_npz`; check that it holds ``kind`` of a version we can read.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not an npz file, truncated or corrupted, holds pickled objects, is another kind of file,
        or was written by a newer format version.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    with open(path, "rb") as fh:
        head = fh.read(4)
    if head[:2] != b"PK":
        raise ValueError(f"{path} is not an .npz file (no zip header): truncated, corrupted or of another format")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except ValueError as exc:
        if "pickle" in str(exc).lower():
            raise ValueError(f"{path} holds pickled objects; pbdqp never loads pickles") from None
        raise ValueError(f"{path} is not a readable pbdqp file ({exc})") from None
    except (zipfile.BadZipFile, OSError, EOFError, KeyError) as exc:
        raise ValueError(f"{path} is truncated or corrupted ({type(exc).__name__}: {exc})") from None
    if META_KEY not in arrays:
        raise ValueError(f"{path} has no pbdqp metadata; it is not a pbdqp {kind} file")
    try:
        meta = json.loads(str(arrays.pop(META_KEY)))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} has corrupted metadata ({exc})") from None
    if meta.get("kind") != kind:
        raise ValueError(f"{path} holds a {meta.get('kind')!r}, not a {kind!r}")
    if int(meta.get("version", 0)) > version:
        raise ValueError(f"{path} was written by format version {meta.get('version')} of {kind}; this pbdqp reads up to version {version}")
    return arrays, meta

"""CSV exports, one file per demonstration: a time column in seconds (named ``time``, ``t``,
``timestamp`` or ``stamp``, or the first column) and one column per joint named like the joint;
further columns (a gripper's width) are kept like joints. Read as one JointState topic, ``csv``."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..streams import JOINT_STATE, Recording, RecordingError, Stream

NAME = "csv"
TOPIC = "csv"
TIME_COLUMNS = ("time", "t", "timestamp", "stamp", "time_s", "seconds")


def accepts(path: Path) -> bool:
    """A file ending in ``.csv``."""
    return path.is_file() and path.suffix.lower() == ".csv"


def read(path: Path, select) -> Recording:
    """The recording of a CSV file (see :mod:`pbdqp.recordings.readers.base`)."""
    path = Path(path)
    topics = {TOPIC: JOINT_STATE}
    wanted = set(select(dict(topics)))
    try:
        with open(path, newline="") as fh:
            first = fh.readline()
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingError(f"{path.name}: cannot read it as a CSV recording ({exc})") from None
    if not first.strip():
        raise RecordingError(f"{path.name}: the CSV file is empty")
    header = [c.strip() for c in next(csv.reader([first]))]
    if len(header) < 2:
        raise RecordingError(f"{path.name}: a CSV recording needs a time column and joint columns, got {header}")
    lowered = [c.lower() for c in header]
    time_col = next((lowered.index(c) for c in TIME_COLUMNS if c in lowered), 0)
    try:  # numpy's parser; on any trouble the rows are read one by one to say which line is wrong
        data = np.loadtxt(io.StringIO(text), delimiter=",", ndmin=2) if text.strip() else np.empty((0, len(header)))
        if data.shape[1] != len(header):
            raise ValueError
    except ValueError:
        data = _careful(path, header, text)
    names = [h for i, h in enumerate(header) if i != time_col]
    streams = {}
    if TOPIC in wanted:
        streams[TOPIC] = Stream(JOINT_STATE, data[:, time_col].copy(), np.delete(data, time_col, axis=1), names, "")
    return Recording(path, NAME, topics, streams)


def _careful(path: Path, header: list, text: str) -> np.ndarray:
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    data = np.empty((len(rows), len(header)))
    for k, row in enumerate(rows):
        if len(row) != len(header):
            raise RecordingError(f"{path.name}: line {k + 2} has {len(row)} values for {len(header)} columns (truncated?)")
        try:
            data[k] = [float(c) for c in row]
        except ValueError:
            raise RecordingError(f"{path.name}: line {k + 2} holds a value that is not a number: {row}") from None
    return data

"""Recorded demonstrations: ROS 1 bags, ROS 2 bags (sqlite3 or MCAP), MCAP files and CSV, read,
matched onto a robot's joints, trimmed of still periods, checked for outliers and turned into a
task folder (``pbdqp import``).

- :func:`import_recordings`: files in, a :class:`~pbdqp.DemoSet` and a scene out
- :func:`read_recording`: one file as read (:class:`Recording`), every format behind one signature
  (:mod:`pbdqp.recordings.readers`)
- :func:`write_recording`: θ (and a gripper, an object pose, other topics) written with rosbags'
  own writers or as CSV — for tests, examples and exporting
"""

from .importer import ImportResult, import_recordings, read_one
from .readers import READERS, read as read_recording
from .streams import Recording, RecordingError, Stream
from .writers import write_recording

__all__ = ["import_recordings", "read_one", "ImportResult", "read_recording", "READERS", "Recording", "Stream",
           "RecordingError", "write_recording"]

"""Importing recorded demonstrations: 42 recordings of a 7-joint arm (the Panda) at 500 Hz, about
5 s each, with two finger joints beside the arm's and three other topics (the end effector's
PoseStamped and /tf at 100 Hz, a Bool button at 10 Hz), read, trimmed, checked and resampled.

Run: python benchmarks/recordings.py

The recordings are written once per format by ``pbdqp.recordings.synthetic`` (rosbags' own
writers; CSV holds the joints only). "import" is ``import_recordings`` end to end (reading every
file, matching joints, trimming, outlier flags, resampling to T = 100, without writing the task);
"1 process" reads in this process (the default), "2 processes" in two spawned worker processes.
Median and p90 of 3 runs each, side by side in one run.
"""

import tempfile
from pathlib import Path

from _common import machine, table, timeit
from pbdqp.recordings import import_recordings
from pbdqp.recordings.synthetic import write_reaching_set
from pbdqp.scenes import load

N = 42


def main():
    robot = load("panda_cube").robot
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in ("rosbag1", "rosbag2", "mcap", "csv"):
            info = write_reaching_set(Path(tmp) / fmt, robot, n=N, seed=7, fmt=fmt, durations=(2.5, 3.5), still=(0.5, 1.5))
            samples = 0
            for workers in (1, 2):
                result = None

                def run():
                    nonlocal result
                    result = import_recordings("bench", info["files"], robot, write=False, workers=workers)

                med, p90 = timeit(run, repeat=3)
                samples = sum(r.samples for r in result.recordings)
                rows.append((fmt, N, samples, f"{workers} process{'es' if workers > 1 else ''}", round(med, 2), round(p90, 2),
                             len(result.flags)))
    print(table(("format", "recordings", "joint samples", "reading in", "import median [s]", "p90 [s]", "flagged"), rows))
    print()
    print(f"{machine()}. Rerun: python benchmarks/recordings.py")


if __name__ == "__main__":
    main()

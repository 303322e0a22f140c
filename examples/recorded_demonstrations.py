"""Your recorded demonstrations: ROS bags in, a task folder out, learned and reproduced.

Run: python examples/recorded_demonstrations.py [FOLDER]   (needs the robots extra)

Writes eight reaching recordings of the Panda as ROS 1 bags (500 Hz, still periods at both ends,
extra joints and topics, one recording that ends far from the others: what kinesthetic teaching
gives), imports them with ``pbdqp.recordings.import_recordings`` (trimmed, checked, the outlier
flagged and dropped), learns the skill and reaches each demonstrated target.
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

from pbdqp import learn, reproduce
from pbdqp.recordings import import_recordings
from pbdqp.recordings.synthetic import write_reaching_set
from pbdqp.scenes import load


def main(folder=None):
    folder = Path(folder or tempfile.mkdtemp())
    panda = load("panda_cube").robot
    write_reaching_set(folder / "bags", panda, n=8, seed=5, cut_short=False)
    first = import_recordings("reach", [folder / "bags"], panda, write=False)
    for name, reasons in first.flags.items():
        print(f"flagged {name}: {'; '.join(reasons)}")
    result = import_recordings("reach", [folder / "bags"], panda, drop=list(first.flags), tasks=folder / "tasks")
    print(f"imported {result.demos.n} demonstrations → {result.folder}")
    skill = learn(result.demos)
    errors = []
    for target in result.demos.objects:
        rep = reproduce(skill, panda, target, space="joint")  # the robot's joint, velocity and acceleration limits
        errors.append(np.linalg.norm(rep.x[-1, :3] - target))
    spread = np.ptp(result.demos.objects, axis=0).max()
    print(f"reaching the demonstrated targets: median {1e3 * np.median(errors):.1f} mm, worst {1e3 * max(errors):.1f} mm "
          f"(targets spread over {1e3 * spread:.0f} mm)")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)

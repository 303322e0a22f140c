"""The whole `pbdqp run chess` command (learn, reproductions at the test positions, figures,
playback page, files), median and p90 of 5 runs in fresh processes after one warm-up run.

Run: python benchmarks/cli.py
"""

import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import machine, table


def main():
    times = []
    with tempfile.TemporaryDirectory() as out:
        for k in range(6):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "pbdqp", "run", "chess", "--out", out, "--force"], check=True,
                           capture_output=True)
            if k:  # the first run warms the file caches (and compiles the kernel on a first installation)
                times.append(time.perf_counter() - t0)
    print(f"machine: {machine()}")
    print(table(("command", "median s", "p90 s"), [("pbdqp run chess", float(np.median(times)), float(np.percentile(times, 90)))]))
    print("\nRerun: python benchmarks/cli.py")


if __name__ == "__main__":
    main()

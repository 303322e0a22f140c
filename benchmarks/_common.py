"""Shared helpers of the benchmark scripts: timing medians and p90, a plain table, the machine."""

from __future__ import annotations

import datetime
import os
import platform
import time

import numpy as np


def timeit(fn, repeat: int = 7, number: int = 1):
    """Median and 90th percentile (seconds per call) of ``repeat`` runs of ``number`` calls."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return float(np.median(times)), float(np.percentile(times, 90))


def paired_times(fns: dict, rounds: int = 15, calls: int = 10) -> dict:
    """Median and p90 (seconds per call) of each callable of ``fns`` (name → callable), timed in
    alternating rounds (``calls`` calls of each per round, the first of them a warm-up, each
    timed), so that every pair compared shares the machine's state over the run."""
    times = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            fn()
            for _ in range(calls - 1):
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
    return {name: (float(np.median(v)), float(np.percentile(v, 90))) for name, v in times.items()}


def per_call_times(fn, calls):
    """Per-call wall times (seconds) of fn(arg) for each arg."""
    out = []
    for arg in calls:
        t0 = time.perf_counter()
        fn(arg)
        out.append(time.perf_counter() - t0)
    return np.array(out)


def table(headers, rows):
    cells = [[str(h) for h in headers]] + [[f"{v:.3g}" if isinstance(v, float) else str(v) for v in r] for r in rows]
    w = [max(len(c[i]) for c in cells) for i in range(len(headers))]
    lines = ["| " + " | ".join(c[i].ljust(w[i]) for i in range(len(headers))) + " |" for c in cells]
    lines.insert(1, "|" + "|".join("-" * (x + 2) for x in w) + "|")
    return "\n".join(lines)


def reference_loop() -> float:
    """Seconds a fixed pure-Python loop takes (the sum of the squares of 0 … 10⁷ − 1, one core): the
    machine's state at the moment it runs. These machines are shared: the loop reads about 0.65 s
    when the other tenants are idle and 0.8–1.5 s when they are busy, and every figure of a run
    moves with it."""
    t0 = time.perf_counter()
    sum(i * i for i in range(10**7))
    return time.perf_counter() - t0


def machine() -> str:
    """One line naming the machine, the cores, the date of the run and the :func:`reference_loop`
    at the time of the call."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            names = [line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {datetime.date.today().isoformat()}; "
            f"reference loop {reference_loop():.2f} s")

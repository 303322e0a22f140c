"""What the phase costs: one reproduce() call and a Controller's 99 ticks, phase=False against
phase=True, chess (HOAP-2) at a shipped position from the learned start (nothing lags: the same
motion), in alternating rounds of one run; and from a start 0.3 rad away, where the paced run waits.

Run: python benchmarks/phase.py
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from _common import machine, table
from pbdqp import Controller, learn, reproduce
from pbdqp.scenes import load

ROUNDS, CALLS = 7, 50


def ticks(controller, o):
    theta = controller.reset(o)
    while not controller.done:
        theta = controller.step(theta)


def main():
    warnings.simplefilter("ignore")
    task = load("chess")
    robot, skill = task.robot, learn(task.demos)
    o = task.demos.objects[2]
    away = robot.clip(skill.demos.theta[0, 0] + 0.3 * (-1.0) ** np.arange(robot.n_joints))
    controllers = {p: Controller(skill, robot, phase=p) for p in (False, True)}
    cases = {}
    for p in (False, True):
        cases[f"reproduce, learned start, phase={p}"] = lambda p=p: reproduce(skill, robot, o, phase=p)
        cases[f"reproduce, start 0.3 rad away, phase={p}"] = lambda p=p: reproduce(skill, robot, o, theta0=away, phase=p)
        cases[f"Controller, 99 ticks, phase={p}"] = lambda p=p: ticks(controllers[p], o)
    times = {name: [] for name in cases}
    for fn in cases.values():  # warm-up: compiled and cached
        fn()
    for _ in range(ROUNDS):
        for name, fn in cases.items():
            for _ in range(CALLS):
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
    rows = []
    for name in cases:
        t = 1e3 * np.array(times[name])
        base = 1e3 * np.array(times[name.replace("phase=True", "phase=False")])
        rows.append((name, round(float(np.median(t)), 3), round(float(np.percentile(t, 90)), 3),
                     round(float(np.median(t) / np.median(base)), 2)))
    print(machine())
    print(table(("call", "median [ms]", "p90 [ms]", "/ phase=False"), rows))
    print("rerun: python benchmarks/phase.py")


if __name__ == "__main__":
    main()

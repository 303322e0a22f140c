"""The sliding step (``Collisions(slide=True)``) beside the collision-constrained step it replaces.

The Panda cube task's skill, obstacles placed across its transport from its free reproduction (the
placements of tests/control/test_sliding.py: walls and a box the greedy controller stops at without
sliding, a wall it passes either way), and the shipped panda_wall task (its wall, nothing blocks).
Side by side in one run, in alternating rounds (the same skill, context, start and warm-up): one
compiled reproduce() call with Collisions held (slide=False) and with sliding. The motions differ
(a held motion waits at the obstacle until the skill's time runs out; a sliding one goes round),
so the step is compared per step: a call's median time over its T − 1 steps; the ratio is
sliding / held per step. Also the Controller's tick (dt = one skill step) on one placement, and how
surely each placement is passed: reached or not at nine margins from 8 to 12 mm (a greedy motion
in contact is sensitive to small changes: a tenth of a millimetre of margin can decide it).

Run: python benchmarks/sliding.py
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

from _common import machine, paired_times, table

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from pbdqp import Controller, learn, reproduce  # noqa: E402
from pbdqp.qp import Collisions  # noqa: E402
from pbdqp.scenes import load  # noqa: E402
from transport import box_on_path, transport, wall  # noqa: E402

PLACEMENTS = {
    "long wall halfway, 3 cm over the hand": lambda: wall(0.5, 0.03, 0.4),
    "long wall halfway, 8 cm over the hand": lambda: wall(0.5, 0.08, 0.4),
    "short wall halfway, 3 cm over the hand": lambda: wall(0.5, 0.03, 0.12),
    "short tall wall near the grasp": lambda: wall(0.4, 0.06, 0.16),
    "6 cm box on the path halfway": lambda: box_on_path(0.5, 0.06),
    "long wall early (passed either way)": lambda: wall(0.35, 0.03, 0.4),
    "8 cm box on the path early (passed either way)": lambda: box_on_path(0.4, 0.08),
}


def row(name, skill, robot, o, obstacles):
    held, sliding = Collisions(robot, obstacles), Collisions(robot, obstacles, slide=True)
    reps = {}

    def run(which, constraint):
        def call():
            reps[which] = reproduce(skill, robot, o, constraints=[constraint])
        return call

    times = paired_times({"held": run("held", held), "sliding": run("sliding", sliding)})
    out = [name]
    per_step = {}
    for which in ("held", "sliding"):
        rep = reps[which]
        steps = len(rep.theta) - 1
        per_step[which] = times[which][0] / steps
        out += ["yes" if rep.reached else ("blocked" if rep.blocked else "no"), steps, 1e3 * times[which][0],
                1e3 * times[which][1], 1e6 * per_step[which]]
    return out + [per_step["sliding"] / per_step["held"]]


def ticks(skill, robot, o, obstacles):
    """Per-tick median and p90 (µs) of the Controller's compiled tick at dt = one skill step, held and sliding."""
    out = {}
    for slide in (False, True):
        ctrl = Controller(skill, robot, constraints=[Collisions(robot, obstacles, slide=slide)])
        theta = ctrl.reset(o)
        ctrl.step(theta)  # warm-up
        per = []
        for _ in range(3):
            theta = ctrl.reset(o)
            while not ctrl.done:
                t0 = time.perf_counter()
                theta = ctrl.step(theta)
                per.append(time.perf_counter() - t0)
        out[slide] = (1e6 * float(np.median(per)), 1e6 * float(np.percentile(per, 90)))
    return out


def main():
    warnings.simplefilter("ignore")
    task, skill, robot, o, free, _ = transport()
    rows = [row(name, skill, robot, o, [make()]) for name, make in PLACEMENTS.items()]
    shipped = load("panda_wall")
    rows.append(row("panda_wall (shipped; nothing blocks)", learn(shipped.demos), shipped.robot,
                    np.array(shipped.scene["object"]["position"]), shipped.obstacles))
    headers = ("obstacle", "held: reached", "steps", "median ms", "p90 ms", "µs/step",
               "sliding: reached", "steps", "median ms", "p90 ms", "µs/step", "sliding / held per step")
    print(table(headers, rows))
    tick = ticks(skill, robot, o, [wall(0.5, 0.03, 0.12)])
    print("\nController tick (short wall, dt = one skill step): held median "
          f"{tick[False][0]:.1f} µs (p90 {tick[False][1]:.1f}), sliding {tick[True][0]:.1f} µs (p90 {tick[True][1]:.1f}); "
          f"sliding / held {tick[True][0] / tick[False][0]:.2f}")
    margins = np.linspace(0.008, 0.012, 9)
    sweep = []
    for name, make in PLACEMENTS.items():
        obstacle = make()
        counts = [sum(reproduce(skill, robot, o, constraints=[Collisions(robot, [obstacle], margin=float(m), slide=slide)]).reached
                      for m in margins) for slide in (False, True)]
        sweep.append((name, f"{counts[0]}/{len(margins)}", f"{counts[1]}/{len(margins)}"))
    print(f"\nReached at {len(margins)} margins, {1e3 * margins[0]:g}–{1e3 * margins[-1]:g} mm:\n")
    print(table(("obstacle", "held", "sliding"), sweep))
    print(f"\n{machine()}. Rerun: python benchmarks/sliding.py")


if __name__ == "__main__":
    main()

"""A detour around an obstacle that blocks the learned motion (pbdqp.detour) beside the greedy
reproduction it replaces: the Panda cube task, the placements across its transport of the test
suite (tests/transport.py: walls and boxes put on the free motion's hand path), 5 detours each,
seeds 0–4 (OMPL's planner samples at random, each seed its own paths: medians and p90 over them).

Run: python benchmarks/detour.py
"""

import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # the placements the tests draw

from _common import machine, per_call_times, table  # noqa: E402
from pbdqp import detour, reproduce  # noqa: E402
from pbdqp.qp import Collisions  # noqa: E402
from transport import box_on_path, transport, wall  # noqa: E402

RUNS = 5
PLACEMENTS = {
    "long wall halfway, top 3 cm over the hand": lambda: wall(0.5, 0.03, 0.4),
    "long wall halfway, 8 cm over": lambda: wall(0.5, 0.08, 0.4),
    "short wall halfway, 3 cm over": lambda: wall(0.5, 0.03, 0.12),
    "short tall wall near the grasp": lambda: wall(0.4, 0.06, 0.16),
    "6 cm box on the path halfway": lambda: box_on_path(0.5, 0.06),
}


def main():
    warnings.simplefilter("ignore")  # the blocked greedy motions' divergence
    task, skill, robot, o, free, _ = transport()
    rows, seen = [], {"greedy": [], "median": [], "p90": [], "plan": [], "reached": 0, "error": [], "clear": []}
    for name, make in PLACEMENTS.items():
        walls = Collisions(robot, [make()])
        reproduce(skill, robot, o, constraints=[walls])  # compiled and cached before timing
        greedy = per_call_times(lambda _: reproduce(skill, robot, o, constraints=[walls]), range(RUNS))
        blocked = reproduce(skill, robot, o, constraints=[walls]).blocked is not None
        reps = []
        times = per_call_times(lambda seed: reps.append(detour(skill, robot, o, [walls], seed=seed)), range(RUNS))
        plan = np.array([r.stats["detour"]["plan_time"] for r in reps])
        refine = np.array([r.stats["detour"]["refine_time"] for r in reps])
        errors = [max(m["error"] for m in r.moments if m["kind"] in ("grasp", "release")) for r in reps]
        clear = min(walls.clearances(r.theta, geometry="meshes").min() for r in reps)
        row = {"greedy": 1e3 * float(np.median(greedy)), "median": float(np.median(times)), "p90": float(np.percentile(times, 90)),
               "plan": float(np.median(plan)), "error": 1e3 * max(errors), "clear": 1e3 * float(clear)}
        for key, value in row.items():
            seen[key].append(value)
        reached = sum(r.reached for r in reps)
        seen["reached"] += reached
        rows.append((name, "blocked" if blocked else "reached", row["greedy"], f"{row['median']:.2f} / {row['p90']:.2f}",
                     f"{row['plan']:.2f}", f"{np.median(refine):.2f}", f"{np.mean([r.stats['detour']['attempts'] for r in reps]):.1f}",
                     f"{reached}/{RUNS}", f"{row['error']:.1f}", f"{row['clear']:.1f}"))
    print(table(("obstacle", "greedy", "greedy ms", "detour s (median / p90)", "plan s", "refine s", "plans",
                 "reached", "grasp/release err max [mm]", "mesh clearance min [mm]"), rows))
    print(f"\nPanda cube task, margin 10 mm, {RUNS} detours per obstacle, seeds 0–{RUNS - 1} (plan: OMPL RRT-Connect; refine: "
          f"optimize_trajectory, piqp). {machine()}.\nRerun: python benchmarks/detour.py")
    print(f"\nThe greedy step takes {min(seen['greedy']):.1f}–{max(seen['greedy']):.1f} ms to say it is blocked (the table's "
          f"greedy column); a detour takes {min(seen['median']):.1f}–{max(seen['median']):.1f} s (medians; p90 ≤ "
          f"{max(seen['p90']):.1f} s), of which planning {min(seen['plan']):.2f}–{max(seen['plan']):.2f} s and the rest the refine; "
          f"{seen['reached']} of {RUNS * len(PLACEMENTS)} meet every moment (grasp and release within {max(seen['error']):.1f} mm) "
          f"and keep ≥ {min(seen['clear']):.1f} mm from the obstacle on the URDF's meshes.")


if __name__ == "__main__":
    main()

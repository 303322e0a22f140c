"""Generalisation on a generated distribution of scenes (pbdqp.scenes.generator), per robot.

Every scene is drawn from a seed (robot, task kind, held orientation, task frames, the teacher's
posture spread 0.05–0.5 rad, timing, spreads, 5–12 demonstrations, noise), taught with the
synthetic teacher and learned; it is then reproduced at positions drawn inside the demonstrated
spread, outside it (1.5–2.5 × the spread from the centre), and inside from a start posture 0.3 rad
away in every joint, by three controllers on the same pairs:

- default: ``reproduce(skill, robot, o)`` (what a user gets),
- paper: ``space="latent", limits=False`` (the paper's analytic controller of VI-C),
- latent QP: ``space="latent"`` with the robot's limits.

Success is the scene's own evaluation (pbdqp.scenes.outcome): every active hand within the grasp
tolerance when it closes and within the goal tolerance at the end (a reach: the goal alone). Rates
are over (scene, position) pairs with Wilson 95 % intervals. "reached ≠ success" counts the rows
whose own judgement (``rep.reached``) disagrees with the evaluation; "false reached" the rows that
say reached while a grasp or goal is beyond tolerance; "longest" the longest reproduction, × the
skill's duration.

The first table is the summary (success rates with their 95 % interval in brackets; the default
controller's false reached over all its rows and its longest reproduction); then every condition
and controller.

Run: python benchmarks/generalisation.py [--scenes N] [--positions P] [--seed S] [--jobs J]
(defaults 10 scenes per robot, 30 positions per scene and condition: 300 pairs per robot)
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from _common import machine, table

CONTROLLERS = {"default": {}, "paper": {"space": "latent", "limits": False}, "latent QP": {"space": "latent"}}
CONDITIONS = ("inside", "outside", "far start")


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (lower, upper) of k successes in n trials."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def variant(text: str) -> tuple[str, dict]:
    """A controller given as NAME:key=value,... (values read as Python literals), e.g. "d1e6:damping=1e6"."""
    name, _, spec = text.partition(":")
    return name, keywords(spec)


def keywords(spec: str) -> dict:
    """Keywords given as key=value,... (values read as Python literals where they are, else strings)."""
    import ast

    kw = {}
    for item in filter(None, spec.split(",")):
        key, _, value = item.partition("=")
        try:
            kw[key.strip()] = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError):
            kw[key.strip()] = value.strip()
    return kw


def run_scene(args):
    """Rows (robot, label, condition, controller, success, reached, false reached, duration ratio,
    error, seed, position index) of one scene."""
    robot_kind, seed, n_positions, controllers, conditions, learn_kw = args
    warnings.simplefilter("ignore")
    import pbdqp
    from pbdqp.scenes import grasp_points, outcome
    from pbdqp.scenes.generator import draw_positions, far_start, succeeded, teach_scene

    gen, robot, demos = teach_scene(seed, robot=robot_kind)
    skill = pbdqp.learn(demos, **learn_kw)
    duration = float(skill.t[-1] - skill.t[0]) if hasattr(skill, "t") else float(demos.t[-1] - demos.t[0])
    rng = np.random.default_rng([seed, 1])
    rows = []
    for condition in conditions:
        where = "outside" if condition == "outside" else "inside"
        for i, (p, frames) in enumerate(draw_positions(gen, rng, n_positions, where)):
            o = None if frames else grasp_points(gen.scene, p, robot)
            theta0 = None
            if condition == "far start":
                base = pbdqp.reproduce(skill, robot, o, frames=frames or None, limits=False, phase=False).theta[0]
                theta0 = far_start(robot, base)
            for name, kw in controllers.items():
                try:
                    rep = pbdqp.reproduce(skill, robot, o, frames=frames or None, theta0=theta0, **kw)
                except (ValueError, RuntimeError) as exc:  # an infeasible step or an unreachable object: a failure
                    rows.append((robot_kind, gen.label, condition, name, False, False, False, np.nan, type(exc).__name__, seed, i))
                    continue
                res = outcome(rep, gen.scene, robot)
                ok = succeeded(res, gen.scene)
                reached = bool(rep.reached)
                rows.append((robot_kind, gen.label, condition, name, ok, reached, reached and not ok,
                             float(rep.t[-1] - rep.t[0]) / duration, "", seed, i))
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", type=int, default=10, help="scenes per robot")
    parser.add_argument("--positions", type=int, default=30, help="positions per scene and condition")
    parser.add_argument("--seed", type=int, default=1000, help="the first scene seed")
    parser.add_argument("--jobs", type=int, default=os.cpu_count(), help="processes")
    parser.add_argument("--robots", default=None, help="comma-separated robots (default: all)")
    parser.add_argument("--variant", action="append", default=[], help="another controller, NAME:key=value,... "
                        "(reproduce's keywords, e.g. d1e6:damping=1e6); repeatable")
    parser.add_argument("--learn", default="", help="learn()'s keywords, key=value,... (e.g. length=0.003)")
    parser.add_argument("--conditions", default=",".join(CONDITIONS), help="comma-separated, of: " + ", ".join(CONDITIONS))
    args = parser.parse_args()
    from pbdqp.scenes.generator import ROBOTS

    from tqdm import tqdm

    robots = args.robots.split(",") if args.robots else list(ROBOTS)
    controllers = dict(CONTROLLERS)
    controllers.update(variant(v) for v in args.variant)
    conditions = args.conditions.split(",")
    learn_kw = keywords(args.learn)
    work = [(r, args.seed + k, args.positions, controllers, conditions, learn_kw) for r in robots for k in range(args.scenes)]
    start = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for part in tqdm(pool.map(run_scene, work), total=len(work), desc="scenes", unit="scene"):
            rows.extend(part)
    elapsed = time.perf_counter() - start
    def rate(sel):
        n, k = len(sel), sum(x[4] for x in sel)
        lo, hi = wilson(k, n)
        return f"{100 * k / max(n, 1):.1f} % ({100 * lo:.0f}–{100 * hi:.0f})"

    summary = []
    for r in robots:
        mine = [x for x in rows if x[0] == r]
        cells = [r, str(len({x[9] for x in mine}))]
        for condition, name in (("inside", "default"), ("inside", "paper"), ("far start", "default"), ("outside", "default")):
            sel = [x for x in mine if x[2] == condition and x[3] == name]
            cells.append(rate(sel) if sel else "-")
        default = [x for x in mine if x[3] == "default"]
        cells += [f"{sum(x[6] for x in default)}/{len(default)}", f"{np.nanmax([x[7] for x in default]):.3f}×" if default else "-"]
        summary.append(cells)
    print(table(("robot", "scenes", "inside: default", "inside: paper", "far start: default", "outside: default",
                 "default: false reached", "default: longest"), summary))
    print()
    print(f"{len(work)} scenes (seeds {args.seed}…{args.seed + args.scenes - 1} per robot), {args.positions} positions per "
          f"scene and condition, {elapsed:.0f} s. {machine()}.")
    print(f"Rerun: python benchmarks/generalisation.py --scenes {args.scenes} --positions {args.positions} --seed {args.seed}")
    print()
    print("Every condition and controller (success: grasp and goal within tolerance by the scene's evaluation):")
    print()
    out = []
    for r in robots:
        for condition in conditions:
            for name in controllers:
                sel = [x for x in rows if x[0] == r and x[2] == condition and x[3] == name]
                n, k = len(sel), sum(x[4] for x in sel)
                lo, hi = wilson(k, n)
                disagree = sum(x[4] != x[5] for x in sel)
                false = sum(x[6] for x in sel)
                longest = np.nanmax([x[7] for x in sel]) if sel else np.nan
                out.append((r, condition, name, f"{k}/{n}", f"{100 * k / max(n, 1):.1f} %", f"{100 * lo:.1f}–{100 * hi:.1f} %",
                            f"{disagree}/{n}", f"{false}/{n}", f"{longest:.3f}×"))
    print(table(("robot", "positions", "controller", "success", "rate", "Wilson 95 %", "reached ≠ success",
                 "false reached", "longest"), out))
    print()
    worst = {}
    for x in rows:
        if x[2] == "inside" and x[3] == "default" and not x[4]:
            worst.setdefault((x[0], x[1]), 0)
            worst[(x[0], x[1])] += 1
    if worst:
        print("inside misses of the default controller by scene:")
        for (r, label), k in sorted(worst.items(), key=lambda kv: -kv[1]):
            print(f"  {r}: {label}: {k}")
        print()
    false = [x for x in rows if x[6]]
    if false:
        print("false reached, by scene (robot, seed, condition: position and controller):")
        grouped = {}
        for x in false:
            grouped.setdefault((x[0], x[9], x[2], x[1]), []).append(f"{x[10]} {x[3]}")
        for (r, seed, condition, label), cases in grouped.items():
            print(f"  {r} {seed} {condition} ({label}): {', '.join(cases)}")


if __name__ == "__main__":
    main()

"""Obstacles across the transport of generated pick-and-place tasks, the held object in the model.

Run: python benchmarks/obstacle_placements.py                 (26 + 26 placements per robot, ~25 min on 2 cores)
     python benchmarks/obstacle_placements.py --placements 2  (a quick look)

For the Panda and the UR5: a generated pick and place (:func:`pbdqp.scenes.generator.teach_scene`,
no task frames, its place spot 25–40 cm from the object), learned; a 4 cm cube held from the
gripper's closing to its opening (:class:`pbdqp.geometry.HeldObject`); one obstacle across the
transport (:func:`pbdqp.scenes.placements.across_transport`: a wall, a box or a post, 0.25–0.75
along the held hand's path, its top 1–8 cm above it, 4–40 cm wide, standing on the table), the
scene's centre and three positions drawn inside the demonstrated spread. Seeds 0, 1, … are taken
in turn until a robot has its placements (a seed whose transport leaves no placement with the
task's ends clear is passed over, and counted). At each position: the
greedy reproduction with Collisions (margin 1 cm, the cube attached), and where it is blocked the
detour (:func:`pbdqp.detour`). Each (placement, position) is labelled passable when OMPL finds a
joint-space path from the free motion's grasp posture to its release posture keeping the margin
for the arm and the cube (RRTConnect, 60 s, the detour's validity checker). Beside each, its
impassable counterpart (:func:`pbdqp.scenes.placements.over_put_down`): the same kinds of obstacle
over the put-down end of the transport (0.9–1.0 along it), kept where the cube put down at one of the
positions would keep less than the margin from it; its pairs are labelled by the same search.

"done": grasp and goal within 1 cm (the scene's evaluation) and the clearance at least the margin
less 1 mm for the arm (coal, the URDF's collision meshes, every posture) and for the cube (coal,
its box carried rigidly by the hand, the postures it is held at). "said blocked": the reproduction
says what blocked it and is not reached.
"""

import argparse
import time
import warnings

import numpy as np

from _common import machine, paired_times, table
import pbdqp
from pbdqp.geometry import HeldObject, grasp_window
from pbdqp.planning.detour import joint_bounds
from pbdqp.qp import Collisions
from pbdqp.scenes import generator, grasp_points, outcome
from pbdqp.scenes.placements import across_transport, over_put_down, passable

MARGIN, CUBE, LABEL_TIME = 0.01, 0.04, 60.0
ROBOTS = ("panda", "ur5")


def placement_rows(robot_kind, skill, robot, gen, cube, points, free, placement, attached) -> list:
    """A row per position of one placement: reproduced (and detoured where blocked), labelled, judged."""
    window = cube.window
    rows = []
    for o, lf in zip(points, free):
        t0 = time.perf_counter()
        rep = pbdqp.reproduce(skill, robot, o, constraints=[attached])
        detoured, why = False, None
        if rep.blocked is not None:
            went = pbdqp.detour(skill, robot, o, [attached])
            detoured = True
            d = went.stats["detour"] or {}
            why = d.get("why")
            if d.get("planned"):
                rep = went
        seconds = time.perf_counter() - t0
        label = passable(robot, lf.theta[window[0]], lf.theta[window[1] - 1], [attached], joint_bounds(robot, []), LABEL_TIME)
        arm = float(attached.clearances(rep.theta, geometry="meshes").min())
        on = cube.held_along(rep.phase)
        held = float(attached.held_clearances(rep.theta[on]).min()) if on.any() else np.inf
        met = generator.succeeded(outcome(rep, gen.scene, robot), gen.scene)
        rows.append(dict(robot=robot_kind, kind=placement.kind, passable=label, detoured=detoured, seconds=seconds, why=why,
                         done=bool(met and arm >= MARGIN - 1e-3 and held >= MARGIN - 1e-3), reached=bool(rep.reached),
                         said=rep.blocked is not None or rep.missed is not None, arm=arm, held=held))
    return rows


def scene_runs(robot_kind: str, seed: int, timing: bool = False):
    """The rows of one generated scene and its placement (one per position), and the paired timing
    of reproduce() with and without the cube's rows when ``timing``."""
    gen, robot, demos = generator.teach_scene(seed, robot=robot_kind, kind="pick_place", frames="none", transport=(2.5, 4.0))
    skill = pbdqp.learn(demos)
    hand = gen.scene["active_hands"][0]
    window = grasp_window(skill.hand_commands(), robot.hand_names.index(hand))
    cube = HeldObject("box", [CUBE] * 3, hand, window=window)
    centre = np.array(gen.scene["object"]["position"], float)
    positions = [centre] + [p for p, _ in generator.draw_positions(gen, np.random.default_rng([seed, 8]), 3)]
    points = [grasp_points(gen.scene, p, robot) for p in positions]
    free = [pbdqp.reproduce(skill, robot, o) for o in points]
    try:
        placement, attached = across_transport(skill, robot, gen.scene, cube, free, np.random.default_rng([seed, 7]), MARGIN,
                                               seed=seed)
    except ValueError:
        return [], None
    rows = [dict(r, where="across") for r in placement_rows(robot_kind, skill, robot, gen, cube, points, free, placement, attached)]
    try:  # the impassable counterpart: the same obstacles over the put-down spot
        shut, closed = over_put_down(skill, robot, gen.scene, cube, free, np.random.default_rng([seed, 9]), MARGIN, seed=seed)
        rows += [dict(r, where="put-down") for r in placement_rows(robot_kind, skill, robot, gen, cube, points, free, shut, closed)]
    except ValueError:
        pass
    timed = None
    if timing:
        plain = Collisions(robot, [placement.obstacle], margin=MARGIN)
        o = points[0]
        timed = paired_times({"without": lambda: pbdqp.reproduce(skill, robot, o, constraints=[plain]),
                              "with": lambda: pbdqp.reproduce(skill, robot, o, constraints=[attached])}, rounds=8, calls=6)
    return rows, timed


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=26, help="placements per robot")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    rows, timings, passed = [], [], {}
    for robot_kind in ROBOTS:
        seed, placed = 0, 0
        while placed < args.placements:
            found, timed = scene_runs(robot_kind, seed, timing=not timings or timings[-1][0] != robot_kind)
            rows += [dict(r, seed=seed) for r in found]
            placed += bool(found)
            passed[robot_kind] = passed.get(robot_kind, 0) + (not found)
            if timed:
                timings.append((robot_kind, timed))
            seed += 1
    out = []
    for robot_kind in ROBOTS + ("all",):
        mine = [r for r in rows if robot_kind in ("all", r["robot"])]
        places = len({(r["robot"], r["seed"], r["where"]) for r in mine})
        passable_places = len({(r["robot"], r["seed"], r["where"]) for r in mine if r["passable"]})
        ok = [r for r in mine if r["passable"]]
        shut = [r for r in mine if not r["passable"]]
        det = np.array([r["seconds"] for r in ok if r["detoured"]])
        share = np.floor(1000 * np.mean([r["done"] for r in ok])) / 10 if ok else 0.0  # rounded down: 207 of 208 is not 100 %
        out.append((robot_kind, places, passable_places, len(ok), f"{sum(r['done'] for r in ok)} of {len(ok)} ({share:g} %)" if ok else "-",
                    sum(r["detoured"] for r in ok), f"{np.median(det):.2f} / {det.max():.2f}" if det.size else "-",
                    f"{sum(r['said'] and not r['reached'] for r in shut)} of {len(shut)}"))
    print(table(("robot", "placements", "passable placements", "passable (placement, position)", "done", "detours",
                 "passable: detour s, median / max", "impassable said blocked"), out))
    print(f"\nSeeds passed over (no placement keeps the task's ends clear): {', '.join(f'{k} {v}' for k, v in passed.items())}")
    print("By obstacle kind (passable pairs): " + ", ".join(
        f"{k} {sum(r['done'] for r in rows if r['passable'] and r['kind'] == k)}/{sum(r['passable'] and r['kind'] == k for r in rows)}"
        for k in ("wall", "box", "post")))
    for where in ("across", "put-down"):
        mine = [r for r in rows if r["where"] == where]
        print(f"Placed {where}: {len({(r['robot'], r['seed']) for r in mine})} placements, {sum(r['passable'] for r in mine)} of "
              f"{len(mine)} (placement, position) passable; impassable ones reached: {sum(r['reached'] for r in mine if not r['passable'])}"
              + (f"; their detours {max(r['seconds'] for r in mine if not r['passable'] and r['detoured']):.2f} s at most"
                 if any(not r["passable"] and r["detoured"] for r in mine) else ""))
    worst = min((r for r in rows if r["passable"]), key=lambda r: min(r["arm"], r["held"]), default=None)
    if worst:
        print(f"Least clearance of a passable pair: arm {1000 * worst['arm']:.1f} mm, cube {1000 * worst['held']:.1f} mm "
              f"(margin {1000 * MARGIN:.0f} mm)")
    missed = [r for r in rows if r["passable"] and not r["done"]]
    for r in missed[:6]:
        print(f"  not done: {r['robot']} seed {r['seed']} {r['kind']}: {r['why'] or 'refined but missed'}")
    print("\nOne reproduce() with and without the cube's rows (the first placement of each robot, alternating rounds):\n")
    print(table(("robot", "without, ms", "with, ms", "×"), [(k, f"{t['without'][0] * 1e3:.2f}", f"{t['with'][0] * 1e3:.2f}",
                                                         f"{t['with'][0] / t['without'][0]:.2f}") for k, t in timings]))
    print(f"\n{machine()}\nRerun: python benchmarks/obstacle_placements.py")


if __name__ == "__main__":
    main()

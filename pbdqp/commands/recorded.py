"""``pbdqp import`` (recordings in, a task folder out) and ``pbdqp teach`` (the synthetic teacher's demonstrations)."""

from __future__ import annotations

import time
from pathlib import Path

from .common import CLIError, load_task, numbers_of, robot_of


def cmd_import(args):
    from ..kinematics.robot import Robot
    from ..recordings import import_recordings
    from ..recordings.cleaning import HAND_STILL, NOISE_FACTOR
    from ..scenes.report import format_table

    hands = [h for h in args.hands.split(",") if h]
    joints = [j for j in args.joints.split(",") if j] if args.joints else None
    robot = Robot.from_urdf(args.robot, joints=joints, hands=hands, package_dirs=args.package_dir)
    root = Path(args.tasks)
    if (root / args.name / "scene.toml").exists() and not args.force:
        raise CLIError(f"{root / args.name} holds a task already; choose another NAME or pass --force")
    numbers = numbers_of(args.object)
    objects = numbers if numbers is not None else args.object
    table = {"urdf": args.robot if str(args.robot).startswith("package://") else str(Path(args.robot).resolve()),
             "joints": list(robot.joint_names), "hands": hands}
    if args.package_dir:
        table["package_dirs"] = [str(Path(d).resolve()) for d in args.package_dir]
    t0 = time.perf_counter()
    result = import_recordings(args.name, args.files, robot, topic=args.topic, objects=objects, grippers=args.gripper or (),
                               renames=args.rename or (), drop=args.drop or (), tasks=root, T=args.steps,
                               still_distance=args.still, margin=args.margin, trim=args.trim, robot_table=table,
                               progress=True, workers=args.workers)
    print(format_table(result.rows(), result.HEADERS))
    notes = [f"{r.name}: {', '.join(r.notes)}" for r in result.recordings if r.notes]
    if notes:
        print("\n".join(["", "timing:"] + notes))
    if args.trim:
        print(f"\nstill periods trimmed: the hands within {1e3 * HAND_STILL:g} mm of where they rest and every joint "
              f"within {args.still:g} rad of its resting posture (or {NOISE_FACTOR:g}× the recording's own noise where "
              f"more), {args.margin:g} s kept before the motion and after it; hand in cut [mm]: how far the hands moved "
              "in what was cut")
    flagged = sorted(set(result.flags) - set(result.dropped))
    if flagged:
        print(f"flagged (kept; leave out with --drop): {', '.join(flagged)}")
    print(f"imported {result.demos.n} demonstrations of {args.name} in {time.perf_counter() - t0:.1f} s "
          f"→ {result.folder}; next: pbdqp run {args.name} --tasks {root}")


def cmd_teach(args):
    from .. import scenes
    robot = robot_of(load_task(args.task, args.tasks, taught=False), args)
    t0 = time.perf_counter()
    demos = scenes.teach_task(args.task, robot, root=args.tasks, progress=True)
    print(f"taught {args.task}: n = {demos.n} demonstrations × T = {demos.T} steps in {time.perf_counter() - t0:.1f} s "
          f"→ {scenes.load(args.task, args.tasks).demos_path}")

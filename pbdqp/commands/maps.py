"""``pbdqp map`` (cost and selection maps) and ``pbdqp view`` (meshcat playback)."""

from __future__ import annotations

import sys
import time

import numpy as np

from ..util.files import save_figure
from .common import load_task, out_dir, robot_of, say_kernel, view_of
from .run import frame_args


def cmd_map(args):
    from .. import learn
    from ..scenes.maps import boundary_y, check_grid, cost_map, selection
    from ..viz import figures

    task = load_task(args.task, args.tasks)
    robot = robot_of(task, args)
    task.demos.check_robot(robot)
    check_grid(args.grid, task.demos.T, robot)  # before anything is learned or allocated
    frames = frame_args(task, args)
    out = out_dir(args.out, args.task, args.force)
    t0 = time.perf_counter()
    say_kernel()
    cmap = cost_map(learn(task.demos), robot, task.scene, n=args.grid, space=args.space, yaw=args.yaw or 0.0,
                    frames=frames or None)
    extra = {}
    fig = figures.plot_cost_map(cmap.xs, cmap.ys, cmap.H, title=f"{args.task}: mean H", positions=[task.scene["object"]["position"]],
                                 view=view_of(robot))
    save_figure(fig, out / "cost_map.png")
    figures.plt.close(fig)
    pair = task.scene.get("pair")
    if pair:
        other = load_task(pair, args.tasks)
        omap = cost_map(learn(other.demos), robot, other.scene | {"map": task.scene["map"]}, n=args.grid, space=args.space)
        own_left = task.scene.get("arm") == "left"
        left, right = (cmap, omap) if own_left else (omap, cmap)
        left_better = selection(left, right)
        fig = figures.plot_selection_map(cmap.xs, cmap.ys, left_better, view=view_of(robot))
        save_figure(fig, out / "selection_map.png")
        figures.plt.close(fig)
        extra = {"H_left": left.H, "H_right": right.H, "left_better": left_better}
        b = boundary_y(cmap.xs, cmap.ys, left_better)
        print(f"left/right boundary: y = {np.nanmean(b) * 1000:+.1f} mm on average (max |y| {np.nanmax(np.abs(b)) * 1000:.1f} mm)")
    path = cmap.save(out / "cost_map.npz", **extra)
    print(f"{args.grid} × {args.grid} cost map of {args.task} in {time.perf_counter() - t0:.1f} s: "
          f"mean H from {cmap.H.min():.3g} to {cmap.H.max():.3g} → {path}")


def cmd_view(args):
    import signal

    from .. import learn, reproduce
    from ..scenes.folders import grasp_points, nominal_frames, task_parameterized
    from ..viz.playback import Playback

    task = load_task(args.task, args.tasks)
    robot = robot_of(task, args)
    skill = learn(task.demos)
    centre = task.scene["object"]["position"]
    frames = nominal_frames(task.scene, centre) if task_parameterized(task.scene) else None  # at their scene poses
    rep = reproduce(skill, robot, grasp_points(task.scene, centre, robot), space=args.space, frames=frames)
    # a terminated `pbdqp view` still closes the meshcat server (it runs in a session of its own)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    with Playback(robot) as pb:
        pb.add_scene(task.scene)
        pb.add(rep, demos=skill.demos, skill=skill)
        print(f"meshcat playback of {args.task}: {pb.url}  (Ctrl-C to stop)", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass

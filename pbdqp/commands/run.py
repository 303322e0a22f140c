"""``pbdqp run``: the contexts of the command line, the task learned and reproduced at them, its outputs written."""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from ..util.files import save_figure, write_text
from .common import CLIError, load_task, out_dir, robot_of, view_of
from .kernel import run_engine


def frame_args(task, args) -> dict:
    """The frames given with --frame NAME X Y Z [YAW], name → (4, 4), checked against the scene
    (and --yaw / --frame refused for a task without frames)."""
    from ..scenes.folders import frame_pose, scene_frames, task_parameterized

    declared = scene_frames(task.scene)
    given = {}
    for entry in args.frame or []:
        name, values = entry[0], entry[1:]
        if not declared:
            raise CLIError(f"--frame {name}: task {args.task!r} has no task frames (its object never turns), so --frame does not apply")
        if name not in declared:
            raise CLIError(f"--frame {name}: task {args.task!r} has no frame {name!r}; its frames are {', '.join(sorted(declared))}")
        try:
            given[name] = frame_pose([float(v) for v in values])
        except ValueError:
            raise CLIError(f"--frame {name} takes X Y Z [YAW] (metres, radians), got {' '.join(values)}") from None
    if not task_parameterized(task.scene) and (args.yaw is not None or given):
        raise CLIError(f"task {args.task!r} has no task frames (its object never turns): --yaw and --frame do not apply")
    return given


def _contexts(task, args) -> list:
    """(position, frames) of the run: the one given on the command line (--object, --yaw, --frame)
    or the scene's test contexts with the demonstrated centre first."""
    from ..learning.frames import yaw_transform
    from ..scenes.folders import evaluation_contexts, nominal_frames, task_parameterized

    given = frame_args(task, args)
    if args.object is None:
        if args.yaw is not None or given:
            raise CLIError("--yaw and --frame need --object X Y Z")
        contexts = evaluation_contexts(task.scene)
        centre = np.array(task.scene["object"]["position"], float)
        if not any(np.allclose(p, centre) for p, _ in contexts):
            contexts.insert(0, (centre, nominal_frames(task.scene, centre) if task_parameterized(task.scene) else {}))
        return contexts
    p = np.array(args.object, float)
    if not np.all(np.isfinite(p)):
        raise CLIError(f"--object takes three finite numbers X Y Z (metres), got {' '.join(f'{v:g}' for v in args.object)}")
    if not task_parameterized(task.scene):
        return [(p, {})]
    frames = {"object": yaw_transform(p, args.yaw or 0.0)}
    frames.update({n: given.get(n, pose) for n, pose in nominal_frames(task.scene).items()})
    return [(p, frames)]


def _refuse_far(robot, task, contexts) -> None:
    """A CLIError for a grasp point far beyond a hand's reach (:meth:`pbdqp.Robot.unit_mistake`)."""
    from ..scenes.runs import grasp_point

    for p, frames in contexts:
        mistake = robot.unit_mistake(grasp_point(task, robot, p, frames))
        if mistake:
            raise CLIError(f"the object at ({', '.join(f'{v:g}' for v in p)}): {mistake}")


def _reproduce_all(skill, robot, task, contexts, args):
    """:func:`pbdqp.scenes.runs.run_contexts` with the command line's options, told on stderr."""
    from ..scenes.runs import run_contexts

    return run_contexts(skill, robot, task, contexts, solver=args.solver, space=args.space, limits=args.limits,
                        phase=getattr(args, "phase", True), engine=getattr(args, "engine", "auto"),
                        obstacles=getattr(args, "obstacles", True), slide=getattr(args, "slide", False),
                        detour=getattr(args, "detour", True), say=lambda text: print(text, file=sys.stderr))


def cmd_run(args):
    t_start = time.perf_counter()
    task = load_task(args.task, args.tasks)
    if args.solver == "analytic" and args.limits:
        raise CLIError("joint limits need a QP solver (e.g. --solver auto or daqp); use --no-limits with --solver analytic")
    robot = robot_of(task, args)
    task.demos.check_robot(robot)
    contexts = _contexts(task, args)  # a malformed --yaw / --frame is refused before anything is learned
    _refuse_far(robot, task, contexts)
    fresh = not (Path(args.out) / args.task).exists()
    out = out_dir(args.out, args.task, args.force)
    try:
        _run(args, task, robot, contexts, out, t_start)
    except BaseException:
        if fresh:  # nothing is left of a run that failed: no empty or half-written folder
            shutil.rmtree(out, ignore_errors=True)
        raise


def _run(args, task, robot, contexts, out, t_start):
    """cmd_run after its checks: learn, reproduce, print and write into ``out``."""
    from .. import learn
    from ..scenes.report import (
        TABLE2_COLUMNS,
        TABLE2_HEADERS,
        columns,
        constraint_ratios,
        format_table,
        legend,
        markdown,
        result_headers,
        result_rows,
        table2_rows,
    )
    from ..viz import figures

    args.engine = run_engine()  # before learning: a background compile starts at once
    skill = learn(task.demos)
    print(f"Table II, {args.task}:")
    print(format_table(table2_rows(skill), TABLE2_HEADERS))
    print("columns:\n" + legend(TABLE2_HEADERS, TABLE2_COLUMNS))
    demonstrated = list(task.scene["object"]["position"])
    results, reps = _reproduce_all(skill, robot, task, contexts, args)
    active = [robot.hand_names.index(h) for h in task.scene.get("active_hands", robot.hand_names)]
    spread = np.array(task.scene["object"].get("spread", [0, 0, 0]), float)
    yaw_spread = float(task.scene["object"].get("yaw_spread", 0.0))
    for r in results:
        r["inside_demonstrated_range"] = bool(np.all(np.abs(np.array(r["object_position"]) - demonstrated) <= spread + 1e-9)
                                              and abs(r.get("object_yaw", 0.0)) <= yaw_spread / 2 + 1e-9)
    pair = task.scene.get("pair")
    if pair:
        other = load_task(pair, args.tasks)
        other_skill = learn(other.demos)
        other_results, _ = _reproduce_all(other_skill, robot, other, contexts, args)
        own_arm, other_arm = task.scene.get("arm", args.task), other.scene.get("arm", pair)
        for r, o in zip(results, other_results):
            r["H_mean_" + other_arm] = o["H_mean"]
            r["selected_arm"] = own_arm if r["H_mean"] <= o["H_mean"] else other_arm
    ratios = constraint_ratios(skill, robot, active)
    print(f"\nReproductions ({args.space} space, solver {args.solver}):")
    headers = result_headers(results)
    print(format_table(result_rows(results), headers))
    print("columns:\n" + legend(headers, columns(skill)))
    for r in results:
        where = ', '.join(f'{v:g}' for v in r['object_position'][:3])
        if r.get("missed"):
            print(f"not reached ({where}): {r['missed']}")
        if r["diverged"]:
            print(f"flagged ({where}): {r['diverged']}")
    drawn = [("hand_paths.png", figures.hand_paths(skill, robot, reps, view=view_of(robot))),
             ("latent_y.png", figures.latent_trajectories(skill, "y")),
             ("pca.png", figures.pca_eigenvalues(skill)), ("bic.png", figures.bic_curves(skill))]
    if robot.orientation:
        drawn.append(("hand_orientation.png", figures.hand_orientations(skill, robot, reps)))
    for name, fig in drawn:
        save_figure(fig, out / name)
        figures.plt.close(fig)
    figures_made = [name for name, _ in drawn]
    skill.save(out / "skill.npz")
    written = figures_made + ["skill.npz"]
    playback = None
    try:
        from ..viz.playback import Playback
    except ImportError:
        Playback = None
    if Playback is not None:
        with Playback(robot) as pb:
            pb.add_scene(task.scene)
            pb.add(reps[0], demos=skill.demos, skill=skill)
            playback = pb.save_html(out / "playback.html")
        written.append(playback.name)
    payload = {"task": args.task, "solver": args.solver, "solver_used": sorted({rep.solver for rep in reps}),
               # numba: the compiled kernel; python: the numpy step (an installation's first run, or a solver the kernel has not)
               "engine": sorted({rep.stats.get("engine", "python") for rep in reps}),
               "space": args.space, "limits": bool(args.limits), "phase": bool(getattr(args, "phase", True)),
               "obstacles": [o.to_dict() for o in task.obstacles],
               "obstacles_avoided": bool(args.obstacles) if task.obstacles else None,  # null: no obstacle to avoid
               "sliding": bool(getattr(args, "slide", False)) if task.obstacles else None,
               "table2": [dict(zip(TABLE2_HEADERS, r)) for r in table2_rows(skill)],
               "constraint_ratios": ratios, "results": results, "figures": figures_made,
               "playback": None if playback is None else playback.name}
    write_text(out / "results.json", json.dumps(payload, indent=2))
    write_text(out / "report.md", markdown(args.task, skill, results, ratios, figures_made))
    print(f"\nwrote into {out}: results.json, report.md, {', '.join(written)} in {time.perf_counter() - t_start:.1f} s")

"""The `pbdqp` command line: import, teach, run, map, view (also `python -m pbdqp`)."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .benchmarking.qp_backends import TIME_LIMIT
from .control.prepared import DEFAULT_SPACE
from .errors import PbdqpError
from .util.files import check_writable, save_figure, write_text


class CLIError(Exception):
    """An error reported to the user as one line, exit code 2."""


def _robot(task, args):
    """The task's robot (its scene's [robot] table, HOAP-2 without one), or --robot URDF."""
    from .scenes.folders import scene_robot
    return scene_robot(task.scene, task.path, urdf=getattr(args, "robot", None))


def _say_kernel():
    """Say that the compiled kernel is being compiled (an installation's first run): not when numba's
    cache holds it already."""
    from .control import kernels
    if kernels.available() and not kernels.compiled_yet() and not kernels.cached_on_disk():
        print("compiling the rollout kernel (an installation's first run; ~20–35 s, later runs load it from numba's cache)",
              file=sys.stderr, flush=True)


def _run_engine() -> str:
    """The engine of ``pbdqp run``'s reproductions: "auto" (the compiled kernel: in this process
    already, or in numba's cache), or, on an installation's first run, "python" (the same step in
    numpy, tested equal to the kernel to 1e-9) while ``pbdqp compile`` compiles the kernel into
    numba's cache in a background process, so that this run does not wait the 20–40 s of the compile
    and the runs after it load the kernel. Where no process can be started in the background (not
    POSIX), the kernel is compiled here, as said."""
    from .control import kernels
    from .control.kernels.cache_lock import busy
    if not kernels.available() or kernels.compiled_yet() or kernels.cached_on_disk():
        return "auto"
    if busy() or _compile_in_background():
        print("the compiled kernel is not in numba's cache yet (an installation's first run): this run steps in numpy "
              "(the same arithmetic) while `pbdqp compile` compiles the kernel in the background for the runs after it "
              "(~30 s)", file=sys.stderr, flush=True)
        return "python"
    _say_kernel()
    return "auto"


def _compile_in_background() -> bool:
    """Start ``pbdqp compile`` as a process of its own session (it outlives this one; its output
    discarded): whether it was started."""
    import subprocess
    if os.name != "posix":
        return False
    try:
        subprocess.Popen([sys.executable, "-m", "pbdqp", "compile"], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True, close_fds=True)
    except OSError:
        return False
    return True


def cmd_compile(args):
    """pbdqp compile: the rollout kernel and the judging kernels compiled into numba's cache now, by
    reproducing the shipped chess task once (an installation's first run would compile them
    otherwise); while another process compiles them, wait for it."""
    from . import learn, reproduce, scenes
    from .control import kernels
    from .control.kernels.cache_lock import busy, compiling
    from .scenes.folders import grasp_points, scene_robot
    if not kernels.available():
        raise CLIError("numba does not import: there is nothing to compile (every step runs in numpy)")
    if kernels.cached_on_disk():
        print("the rollout kernel is in numba's cache already")
        return
    if busy():
        print("another process is compiling the rollout kernel: waiting for it", flush=True)
        with compiling():
            pass
        if kernels.cached_on_disk():
            print("the rollout kernel is in numba's cache now (compiled by the other process)")
            return
    start = time.perf_counter()
    task = scenes.load("chess")
    robot = scene_robot(task.scene, task.path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = reproduce(learn(task.demos), robot, grasp_points(task.scene, task.scene["object"]["position"], robot))
        rep.H  # its metric's kernel too (H is computed at its first read)
    print(f"compiled the rollout kernel into numba's cache in {time.perf_counter() - start:.1f} s")


def _view(robot) -> str:
    """The figures' top view: the paper's for HOAP-2, the world's own for any other robot."""
    return "paper" if robot.identity()["name"] == "hoap2" else "world"


def _load_task(name, root=None, taught: bool = True):
    from . import scenes
    task = scenes.load(name, root)
    if taught and task.demos is None:
        raise CLIError(f"task {name!r} has no demonstrations yet; run `pbdqp teach {name}`")
    return task


def _out_dir(base, task_name: str, force: bool) -> Path:
    out = Path(base) / task_name
    marker = out / "results.json"
    if marker.is_file() and not force:
        try:
            previous = json.loads(marker.read_text()).get("task")
        except (OSError, json.JSONDecodeError):
            previous = None
        if previous not in (None, task_name):
            raise CLIError(f"{out} holds results of task {previous!r}; choose another --out or pass --force")
    try:
        check_writable(out)
    except OSError as exc:
        raise CLIError(f"cannot write to output folder {out}: {exc.strerror or exc}") from None
    return out


def _numbers(values):
    try:
        return [float(v) for v in values]
    except ValueError:
        return None


def cmd_import(args):
    from .kinematics.robot import Robot
    from .recordings import import_recordings
    from .recordings.cleaning import HAND_STILL, NOISE_FACTOR
    from .scenes.report import format_table

    hands = [h for h in args.hands.split(",") if h]
    joints = [j for j in args.joints.split(",") if j] if args.joints else None
    robot = Robot.from_urdf(args.robot, joints=joints, hands=hands, package_dirs=args.package_dir)
    root = Path(args.tasks)
    if (root / args.name / "scene.toml").exists() and not args.force:
        raise CLIError(f"{root / args.name} holds a task already; choose another NAME or pass --force")
    numbers = _numbers(args.object)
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
    from . import scenes
    robot = _robot(_load_task(args.task, args.tasks, taught=False), args)
    t0 = time.perf_counter()
    demos = scenes.teach_task(args.task, robot, root=args.tasks, progress=True)
    print(f"taught {args.task}: n = {demos.n} demonstrations × T = {demos.T} steps in {time.perf_counter() - t0:.1f} s "
          f"→ {scenes.load(args.task, args.tasks).demos_path}")


def _frame_args(task, args) -> dict:
    """The frames given with --frame NAME X Y Z [YAW], name → (4, 4), checked against the scene
    (and --yaw / --frame refused for a task without frames)."""
    from .scenes.folders import frame_pose, scene_frames, task_parameterized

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
    from .learning.frames import yaw_transform
    from .scenes.folders import evaluation_contexts, nominal_frames, task_parameterized

    given = _frame_args(task, args)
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


#: an object farther than this many times a hand's reach from its chain's base is refused (a unit mistake)
FAR_FACTOR = 10.0


def _refuse_far(robot, task, contexts) -> None:
    """A CLIError for an object farther than FAR_FACTOR × a hand's reach: positions are metres,
    and such a number is usually millimetres typed for metres."""
    from .scenes.runs import grasp_point

    for p, frames in contexts:
        distance, reach = robot.reach_distances(grasp_point(task, robot, p, frames))
        far = np.flatnonzero(distance > FAR_FACTOR * reach)
        if far.size:
            h = int(far[0])
            raise CLIError(f"the object at ({', '.join(f'{v:g}' for v in p)}) is {distance[h]:.1f} m from the base of the "
                           f"chain of hand {robot.hand_names[h]!r}, {distance[h] / reach[h]:.0f}× its reach of {reach[h]:.3f} m: "
                           f"positions are in metres (millimetres typed?)")


def _reproduce_all(skill, robot, task, contexts, args):
    """:func:`pbdqp.scenes.runs.run_contexts` with the command line's options, told on stderr."""
    from .scenes.runs import run_contexts

    return run_contexts(skill, robot, task, contexts, solver=args.solver, space=args.space, limits=args.limits,
                        phase=getattr(args, "phase", True), engine=getattr(args, "engine", "auto"),
                        obstacles=getattr(args, "obstacles", True), slide=getattr(args, "slide", False),
                        detour=getattr(args, "detour", True), say=lambda text: print(text, file=sys.stderr))


def cmd_run(args):
    t_start = time.perf_counter()
    task = _load_task(args.task, args.tasks)
    if args.solver == "analytic" and args.limits:
        raise CLIError("joint limits need a QP solver (e.g. --solver auto or daqp); use --no-limits with --solver analytic")
    robot = _robot(task, args)
    task.demos.check_robot(robot)
    contexts = _contexts(task, args)  # a malformed --yaw / --frame is refused before anything is learned
    _refuse_far(robot, task, contexts)
    fresh = not (Path(args.out) / args.task).exists()
    out = _out_dir(args.out, args.task, args.force)
    try:
        _run(args, task, robot, contexts, out, t_start)
    except BaseException:
        if fresh:  # nothing is left of a run that failed: no empty or half-written folder
            shutil.rmtree(out, ignore_errors=True)
        raise


def _run(args, task, robot, contexts, out, t_start):
    """cmd_run after its checks: learn, reproduce, print and write into ``out``."""
    from . import learn
    from .viz import figures
    from .scenes.report import (TABLE2_COLUMNS, TABLE2_HEADERS, columns, constraint_ratios, format_table, legend, markdown,
                                result_headers, result_rows, table2_rows)

    args.engine = _run_engine()  # before learning: a background compile starts at once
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
        other = _load_task(pair, args.tasks)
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
    written = []
    drawn = [("hand_paths.png", figures.hand_paths(skill, robot, reps, view=_view(robot))), ("latent_y.png", figures.latent_trajectories(skill, "y")),
             ("pca.png", figures.pca_eigenvalues(skill)), ("bic.png", figures.bic_curves(skill))]
    if robot.orientation:
        drawn.append(("hand_orientation.png", figures.hand_orientations(skill, robot, reps)))
    for name, fig in drawn:
        save_figure(fig, out / name)
        figures.plt.close(fig)
        written.append(name)
    skill.save(out / "skill.npz")
    written.append("skill.npz")
    playback = None
    try:
        from .viz.playback import Playback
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
               "table2": [dict(zip(("variable", "n", "T", "d-1", "D-1", "K"), r)) for r in table2_rows(skill)],
               "constraint_ratios": ratios, "results": results, "figures": [f for f in written if f.endswith(".png")],
               "playback": None if playback is None else playback.name}
    write_text(out / "results.json", json.dumps(payload, indent=2))
    figures_written = [f for f in written if f.endswith(".png")]
    write_text(out / "report.md", markdown(args.task, skill, results, ratios, figures_written))
    print(f"\nwrote into {out}: results.json, report.md, {', '.join(written)} in {time.perf_counter() - t_start:.1f} s")


#: The columns of ``pbdqp evaluate``'s table and what each holds
EVALUATE_COLUMNS = {
    "held out": "the demonstration left out of the learning and reproduced from its own start and object",
    "fold": "the fold it was held out in",
    "end err [mm]": "the hands' last positions against the held-out demonstration's own, mm",
    "grasp err [mm]": "where the hand is when its command closes against where the demonstration's was, mm (-: no grasp)",
    "path dist [mm]": "the mean distance of the hand's path to the closest point of the demonstration's path, mm",
    "fastest / URDF": "the fastest joint speed over its URDF limit (1.00: at the limit, which the controller holds; the "
                      "step is cut to it)",
    "reached": "every moment the demonstrations agree on met, judged by the reproduction itself (as in pbdqp run)",
    "outside": "how far the held-out context lies beyond the others' range, in multiples of their spread (-: inside)",
}


def cmd_evaluate(args):
    from .evaluation import evaluate
    from .scenes.report import format_table, legend, outside_cell
    from .viz import figures

    t_start = time.perf_counter()
    task = _load_task(args.task, args.tasks)
    robot = _robot(task, args)
    task.demos.check_robot(robot)
    folds = "loo" if args.folds == "loo" else _fold_count(args.folds)
    out = _out_dir(args.out, args.task, args.force)
    _say_kernel()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=UserWarning)  # held-out starts and contexts outside: the table's column
        result = evaluate(task.demos, robot, folds=folds)
    rows = [(f.demonstration, f.fold, round(1e3 * f.end_error, 2), "-" if f.grasp_error is None else round(1e3 * f.grasp_error, 2),
             round(1e3 * f.path_distance, 1), round(f.fastest, 2), "-" if f.reached is None else ("yes" if f.reached else "no"),
             outside_cell(f.extrapolation)) for f in result.folds]
    print(f"Cross-validation of {args.task} ({'leave one out' if folds == 'loo' else f'{folds} folds'}, "
          f"{len(result.folds)} demonstrations, joint space with the robot's limits):")
    print(format_table(rows, tuple(EVALUATE_COLUMNS)))
    summary = result.summary()
    line = f"\nend error median {1e3 * summary['end_error']['median']:.2f} mm, max {1e3 * summary['end_error']['max']:.2f} mm"
    if summary["grasp_error"]:
        line += f"; grasp error median {1e3 * summary['grasp_error']['median']:.2f} mm, max {1e3 * summary['grasp_error']['max']:.2f} mm"
    print(line + f"; path distance median {1e3 * summary['path_distance']['median']:.1f} mm (the demonstrations lie "
                 f"{1e3 * summary['demonstration_distance']:.1f} mm from each other); reached {summary['reached']} of {summary['folds']}")
    print("columns:\n" + legend(EVALUATE_COLUMNS, EVALUATE_COLUMNS))
    write_text(out / "evaluation.json", json.dumps({"task": args.task, "folds_rule": args.folds, **result.to_dict()}, indent=2))
    fig = figures.held_out_paths(result, view=_view(robot))
    save_figure(fig, out / "held_out_paths.png")
    figures.plt.close(fig)
    print(f"\nwrote {out / 'evaluation.json'} and {out / 'held_out_paths.png'} in {time.perf_counter() - t_start:.1f} s")


def cmd_solvers(args):
    from .benchmarking import check_solvers, compare_solvers, read_problems, uninstalled_backends, write_problems
    from .benchmarking import report as solvers_report
    from .benchmarking.qp_backends import HORIZON
    from .benchmarking.task_problems import task_problem_sets
    from .benchmarking.settings import check_settings
    from .scenes import available

    t_start = time.perf_counter()
    if args.solvers is not None and not [s for s in args.solvers.split(",") if s]:
        raise CLIError(f"--solvers {args.solvers!r} names no solver (give them as A,B,...)")
    solvers = check_solvers(None if args.solvers is None else [s for s in args.solvers.split(",") if s])
    if "analytic" in solvers and args.problems is None:
        raise CLIError("--solvers: analytic (the closed form −P⁻¹q) takes no constraint, and every step problem "
                       "holds the robot's limits as rows; leave it out")
    if not args.away >= 0:
        raise CLIError(f"--away must be ≥ 0 radians, got {args.away}")
    if not args.time_limit > 0:
        raise CLIError(f"--time-limit must be > 0 seconds, got {args.time_limit}")
    out = Path(args.out) / "solvers"
    if args.problems is not None:
        if args.task:
            raise CLIError("give tasks or --problems DIR, not both")
        try:
            sets = read_problems(args.problems)
        except ValueError as exc:
            raise CLIError(str(exc)) from None
        what = f"{sum(map(len, sets.values()))} problems of {args.problems} (reference: daqp's solution)"
    else:
        if args.task:
            tasks = {name: _load_task(name, args.tasks) for name in args.task}
        else:  # every taught task, each read once
            tasks = {name: task for name in available(args.tasks)
                     if (task := _load_task(name, args.tasks, taught=False)).demos is not None}
        sets, what = task_problem_sets(tasks, lambda task: _robot(task, args), away=args.away, space=args.space)
        _say_kernel()
    try:
        chosen = check_settings(None if args.settings is None else [s for s in args.settings.split(",") if s])
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    result = compare_solvers(sets, solvers, settings=chosen, time_limit=args.time_limit)
    head = (f"{what}; solved = found and within {result.tolerance:g} rad of the reference; time limit {args.time_limit:g} s "
            "per problem")
    missing = uninstalled_backends()
    if missing and args.solvers is None:
        head += f"; not installed here, so not compared (qpsolvers knows them): {', '.join(missing)}"
    print(head + ":")
    horizons = any(k.endswith(HORIZON) for k in sets)
    for title, text in solvers_report.tables(result, horizons):
        print(f"\n{title}\n\n{text}")
    print("\ncolumns:\n" + solvers_report.legend(result.headers(chosen[0])))
    for name in chosen:
        print(f"\nwhich to pick (settings {name}; the fastest that solved every problem, cold and warm):\n"
              + solvers_report.picks_text(result, name))
        print(f"\nnot solved, by status (settings {name}):\n" + solvers_report.failures_text(result, name))
    try:
        out.mkdir(parents=True, exist_ok=True)
        result.write_csv(out / "results.csv")
        files = write_problems(sets, out)
        figure = result.plot(out / "latency.png")
        write_text(out / "report.md", solvers_report.markdown(head, result, horizons, files, figure))
    except OSError as exc:
        raise CLIError(f"cannot write to output folder {out}: {exc.strerror or exc}") from None
    print(f"\nwrote {out / 'results.csv'} ({len(result.results)} rows), {out / 'report.md'}, {out / 'latency.png'}, "
          f"{len(files)} problems in {out / 'problems'} and {out / 'pbdqp_steps.py'} (python pbdqp_steps.py run --author NAME: qpbenchmark on them) "
          f"in {time.perf_counter() - t_start:.1f} s")


def _fold_count(text: str) -> int:
    """The K of --folds K (an integer ≥ 2), or a CLIError."""
    try:
        k = int(text)
    except ValueError:
        raise CLIError(f"--folds must be 'loo' or an integer ≥ 2, got {text!r}") from None
    if k < 2:
        raise CLIError(f"--folds must be 'loo' or an integer ≥ 2, got {k}")
    return k


def cmd_map(args):
    from . import learn
    from .viz import figures
    from .scenes.maps import boundary_y, check_grid, cost_map, selection

    task = _load_task(args.task, args.tasks)
    robot = _robot(task, args)
    task.demos.check_robot(robot)
    check_grid(args.grid, task.demos.T, robot)  # before anything is learned or allocated
    frames = _frame_args(task, args)
    out = _out_dir(args.out, args.task, args.force)
    t0 = time.perf_counter()
    _say_kernel()
    cmap = cost_map(learn(task.demos), robot, task.scene, n=args.grid, space=args.space, yaw=args.yaw or 0.0,
                    frames=frames or None)
    extra = {}
    fig = figures.plot_cost_map(cmap.xs, cmap.ys, cmap.H, title=f"{args.task}: mean H", positions=[task.scene["object"]["position"]],
                                 view=_view(robot))
    save_figure(fig, out / "cost_map.png")
    figures.plt.close(fig)
    pair = task.scene.get("pair")
    if pair:
        other = _load_task(pair, args.tasks)
        omap = cost_map(learn(other.demos), robot, other.scene | {"map": task.scene["map"]}, n=args.grid, space=args.space)
        own_left = task.scene.get("arm") == "left"
        left, right = (cmap, omap) if own_left else (omap, cmap)
        left_better = selection(left, right)
        fig = figures.plot_selection_map(cmap.xs, cmap.ys, left_better, view=_view(robot))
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

    from . import learn
    from . import reproduce
    from .scenes.folders import grasp_points, nominal_frames, task_parameterized
    from .viz.playback import Playback

    task = _load_task(args.task, args.tasks)
    robot = _robot(task, args)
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


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error said in one line (``pbdqp <command> --help`` gives the usage)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _space_option(p, what: str) -> None:
    """--space: the controller's decision space, latent or joint (default DEFAULT_SPACE)."""
    p.add_argument("--space", choices=("latent", "joint"), default=DEFAULT_SPACE, help=f"{what} (default: {DEFAULT_SPACE})")


def _task_options(p, robot_help: str) -> None:
    """--tasks and --robot of a command that reads a task folder."""
    p.add_argument("--tasks", metavar="DIR", help="folder of task folders (default: the shipped tasks/)")
    p.add_argument("--robot", metavar="URDF", help=robot_help)


def _output_options(p) -> None:
    """--out and --force of a command that writes OUT/TASK/."""
    p.add_argument("--out", default="out", help="output folder (default ./out); results go to OUT/TASK/")
    p.add_argument("--force", action="store_true", help="overwrite OUT/TASK even if it holds another task's results")


def build_parser() -> argparse.ArgumentParser:
    from .qp.solvers import available_solvers
    from .recordings import cleaning

    parser = _Parser(prog="pbdqp", description="Robot programming by demonstration with a QP controller weighted by learned "
                                               "inverse covariances (Calinon, Guenter & Billard 2007).")
    sub = parser.add_subparsers(dest="command", required=True)
    robot_help = "URDF file (or package:// URI) replacing the scene's robot file; the scene's joints, hands and rest are kept"
    p = sub.add_parser("import", help="import recorded demonstrations (ROS bags, MCAP, CSV) as a task",
                       description="import recorded demonstrations (ROS 1 bags, ROS 2 bag folders, .mcap, .csv) as a task "
                                   "folder TASKS/NAME (demos.npz and scene.toml)")
    p.add_argument("name", help="the task's name")
    p.add_argument("files", nargs="+", metavar="FILE", help="recordings, or folders of recordings")
    p.add_argument("--robot", metavar="URDF", required=True, help="the robot's URDF file or package:// URI")
    p.add_argument("--hands", metavar="FRAME[,FRAME...]", required=True, help="the controlled hand frames")
    p.add_argument("--joints", metavar="J1,J2,...", help="the joints of θ in order (default: every movable joint of the URDF)")
    p.add_argument("--package-dir", action="append", metavar="DIR", help="a folder that package:// URIs resolve against")
    p.add_argument("--topic", help="the sensor_msgs/JointState topic (default: the recording's only one)")
    p.add_argument("--object", nargs="+", default=["end"], metavar="SPEC",
                   help="the object of each demonstration: end (a reach: where the hand ends), start, a PoseStamped or "
                        "TransformStamped topic, a tf frame (tf:FRAME), or X Y Z in metres; one for all hands or one per hand")
    p.add_argument("--gripper", nargs="+", metavar="NAME[<|>THRESHOLD]",
                   help="one per hand: a std_msgs/Bool or Float64 topic, or a finger joint with a width threshold "
                        "(e.g. finger_joint1<0.03: closed below 3 cm); default: the hands never close")
    p.add_argument("--rename", nargs="+", metavar="OLD=NEW", help="recorded joint names that differ from the URDF's")
    p.add_argument("--drop", nargs="+", metavar="FILE", help="recordings to leave out (by file name)")
    p.add_argument("--tasks", metavar="DIR", default="tasks", help="where the task folder goes (default ./tasks)")
    p.add_argument("--steps", type=int, default=100, metavar="T", help="time steps per demonstration (default 100)")
    p.add_argument("--still", type=float, default=cleaning.STILL_DISTANCE, metavar="RAD",
                   help=f"a joint moving less than this is still (default {cleaning.STILL_DISTANCE} rad; the hands "
                        f"within {1e3 * cleaning.HAND_STILL:g} mm too)")
    p.add_argument("--margin", type=float, default=cleaning.MARGIN, metavar="S",
                   help=f"stillness kept at each end (default {cleaning.MARGIN} s)")
    p.add_argument("--no-trim", dest="trim", action="store_false", help="keep the still periods")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="processes reading the files (default 1; 2 pays for many ROS 2 sqlite3 bags)")
    p.add_argument("--force", action="store_true", help="overwrite TASKS/NAME if it holds a task")
    p.set_defaults(func=cmd_import)
    p = sub.add_parser("solvers", help="every QP backend on the controller's own step problems, cold and warm",
                       description="every QP backend on the step problems of the default controller (joint space, the "
                                   "robot's limits) on the given tasks, cold and warm, in the manner of qpbenchmark")
    p.add_argument("task", nargs="*", help="tasks (default: every taught task)")
    _task_options(p, robot_help)
    p.add_argument("--solvers", metavar="A,B,...", help="backends to compare (default: every installed one but analytic)")
    p.add_argument("--away", type=float, default=0.3, metavar="RAD",
                   help="start this far from the learned start in every joint, alternating signs (default 0.3: the limits bind)")
    _space_option(p, "the controller's decision space of the step problems")
    p.add_argument("--settings", metavar="A,B,...",
                   help="qpbenchmark's settings to run: default, high_accuracy, mid_accuracy, low_accuracy (default: default; "
                        "the others need qpbenchmark, the bench extra)")
    p.add_argument("--problems", metavar="DIR",
                   help="compare on the qpsolvers .npz problems of DIR (e.g. a folder this command wrote) instead of tasks")
    p.add_argument("--time-limit", type=float, default=TIME_LIMIT, metavar="S",
                   help=f"seconds a backend gets per problem before it counts as failed (default {TIME_LIMIT:g}; each backend "
                        "runs in a child process, so a stalled or crashing one does not stop the comparison)")
    p.add_argument("--out", default="out", help="output folder (default ./out); results go to OUT/solvers/")
    p.set_defaults(func=cmd_solvers)
    p = sub.add_parser("evaluate", help="cross-validate a task's skill on its own demonstrations (leave one out or K folds)",
                       description="for each fold: learn on the other demonstrations, reproduce from each held-out one's own "
                                   "start towards its own context, and compare with what it did")
    p.add_argument("task")
    _task_options(p, robot_help)
    p.add_argument("--folds", default="loo", metavar="loo|K", help="leave one out (default) or K contiguous folds")
    _output_options(p)
    p.set_defaults(func=cmd_evaluate)
    p = sub.add_parser("compile", help="compile the controller's kernel into numba's cache now (a first run does it otherwise)",
                       description="compile the rollout kernel (numba) into numba's cache by reproducing the shipped chess "
                                   "task once; an installation's first `pbdqp run` starts this in the background")
    p.set_defaults(func=cmd_compile)
    p = sub.add_parser("teach", help="regenerate a task's demonstrations with the synthetic kinesthetic teacher")
    p.add_argument("task")
    _task_options(p, robot_help)
    p.set_defaults(func=cmd_teach)
    for name, func, helptext in (("run", cmd_run, "learn a task, reproduce it at test positions, write results"),
                                 ("map", cmd_map, "the cost map of mean H over object positions"),
                                 ("view", cmd_view, "serve a meshcat playback of a reproduction")):
        p = sub.add_parser(name, help=helptext, description=helptext)
        p.add_argument("task")
        _task_options(p, robot_help)
        _space_option(p, "controller decision space")
        if name in ("run", "map"):
            p.add_argument("--yaw", type=float, metavar="A", help="the object's turn about the vertical, radians (tasks with task frames)")
            p.add_argument("--frame", nargs="+", action="append", metavar="NAME X Y Z [YAW]",
                           help="a task frame's pose (metres, radians), e.g. --frame goal 0.2 -0.08 -0.05; default its scene pose")
        if name == "run":
            p.add_argument("--object", nargs=3, type=float, metavar=("X", "Y", "Z"), help="one object position, metres")
            p.add_argument("--solver", default="auto", choices=["auto"] + available_solvers(),
                           help="controller backend (default auto: the compiled active-set QP with limits, the analytic step without)")
            p.add_argument("--no-limits", dest="limits", action="store_false",
                           help="do not keep the robot's joint, velocity and acceleration limits (the paper's unconstrained "
                                "controller; allows --solver analytic)")
            p.add_argument("--no-obstacles", dest="obstacles", action="store_false",
                           help="do not keep clear of the scene's [[obstacles]] (they are still drawn and the clearance reported)")
            if name == "run":
                p.add_argument("--slide", action="store_true",
                               help="slide along an obstacle that holds the reproduction back (a push of the blocked body "
                                    "along the obstacle's surface, the way round: pbdqp.qp.Collisions(slide=True)); a "
                                    "detour is planned only where the sliding motion is still blocked")
                p.add_argument("--no-detour", dest="detour", action="store_false",
                               help="where an obstacle blocks the reproduction, say so and stop there (default: plan a detour "
                                    "around it with OMPL and refine it under the learned cost, in the joint space whatever "
                                    "--space, the solver piqp; stderr and results.json say so)")
            p.add_argument("--no-phase", dest="phase", action="store_false",
                           help="run the skill on the paper's clock (default: paced by its phase, which waits while the hands "
                                "lag their aims, a far start or a binding limit; the delay in the table)")
        if name == "map":
            p.add_argument("--grid", type=int, default=40, help="grid points per side (default 40)")
        if name in ("run", "map"):
            _output_options(p)
        p.set_defaults(func=func)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except (CLIError, PbdqpError, ValueError, TypeError, OSError, MemoryError) as exc:
        print(f"pbdqp: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pbdqp: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

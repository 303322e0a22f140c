"""What every command shares: the one-line error, a task's robot and folder, the output folder."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..util.files import check_writable


class CLIError(Exception):
    """An error reported to the user as one line, exit code 2."""


def robot_of(task, args):
    """The task's robot (its scene's [robot] table, HOAP-2 without one), or --robot URDF."""
    from ..scenes.folders import scene_robot
    return scene_robot(task.scene, task.path, urdf=getattr(args, "robot", None))


def say_kernel():
    """Say that the compiled kernel is being compiled (an installation's first run): not when numba's
    cache holds it already."""
    from ..control import kernels
    if kernels.available() and not kernels.compiled_yet() and not kernels.cached_on_disk():
        print("compiling the rollout kernel (an installation's first run; ~20–35 s, later runs load it from numba's cache)",
              file=sys.stderr, flush=True)


def view_of(robot) -> str:
    """The figures' top view: the paper's for HOAP-2, the world's own for any other robot."""
    return "paper" if robot.identity()["name"] == "hoap2" else "world"


def load_task(name, root=None, taught: bool = True):
    from .. import scenes
    task = scenes.load(name, root)
    if taught and task.demos is None:
        raise CLIError(f"task {name!r} has no demonstrations yet; run `pbdqp teach {name}`")
    return task


def out_dir(base, task_name: str, force: bool) -> Path:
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


def numbers_of(values):
    try:
        return [float(v) for v in values]
    except ValueError:
        return None

"""Task folders: ``tasks/<name>/scene.toml`` (the scene) and ``tasks/<name>/demos.npz`` (its demonstrations).

A user adds a task by adding a folder with a scene file (and, optionally, their own recorded
demonstrations saved with :meth:`DemoSet.save`); ``pbdqp teach NAME`` generates synthetic ones.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..kinematics.packages import PREFIX
from ..kinematics.robot import Robot
from ..learning.demos import DemoSet
from ..util.resources import data_dir

#: The entries a scene's ``[robot]`` table may hold.
ROBOT_KEYS = ("urdf", "joints", "hands", "rest", "package_dirs")


def scene_robot(scene: dict, folder, urdf=None) -> Robot:
    """The robot of a scene's ``[robot]`` table (HOAP-2 when the scene has none).

    ``[robot]`` holds ``urdf`` (relative to the task folder, absolute, or ``package://pkg/path``),
    ``hands`` (the controlled frames), optionally ``joints`` (the joints of θ, in order; default:
    every movable joint), ``rest`` (in the order of the joints) and ``package_dirs`` (folders, relative
    to the task folder or absolute, that ``package://`` URIs resolve against). ``urdf`` given here
    replaces the table's file (the command line's ``--robot``), keeping its joints, hands and rest.

    Raises
    ------
    ValueError
        An unknown entry (the message lists the known ones) or a robot the URDF cannot give.
    """
    spec = dict(scene.get("robot") or {})
    unknown = sorted(set(spec) - set(ROBOT_KEYS))
    if unknown:
        raise ValueError(f"scene {scene.get('name')!r}: unknown [robot] entries {unknown}; known: {', '.join(ROBOT_KEYS)}")
    folder = Path(folder)
    if not spec and urdf is None:
        return Robot.hoap2()
    if not spec:  # another file for HOAP-2's joints and hands
        hoap2 = Robot.hoap2()
        return Robot.from_urdf(urdf, joints=hoap2.joint_names, hands=hoap2.hand_names, rest=hoap2.rest)
    path = urdf if urdf is not None else spec.get("urdf")
    if path is None:
        raise ValueError(f"scene {scene.get('name')!r}: [robot] needs a urdf")
    if not str(path).startswith(PREFIX) and not Path(path).is_absolute() and urdf is None:
        path = folder / path
    if "hands" not in spec:
        raise ValueError(f"scene {scene.get('name')!r}: [robot] needs hands (the controlled frames)")
    dirs = [d if Path(d).is_absolute() else folder / d for d in spec.get("package_dirs", [])]
    return Robot.from_urdf(path, joints=spec.get("joints"), hands=spec["hands"], rest=spec.get("rest"), package_dirs=dirs)


@dataclass
class TaskFolder:
    """A task folder: its name, folder, parsed scene and demonstrations (None until taught)."""

    name: str
    path: Path
    scene: dict
    demos: DemoSet | None

    @property
    def demos_path(self) -> Path:
        """Where the task's demonstrations are saved."""
        return self.path / "demos.npz"

    @property
    def robot(self) -> Robot:
        """The scene's robot (:func:`scene_robot`; built once)."""
        if "_robot" not in self.__dict__:
            self.__dict__["_robot"] = scene_robot(self.scene, self.path)
        return self.__dict__["_robot"]


def grasp_points(scene: dict, position, robot) -> np.ndarray:
    """o of eq. 1 for an object placed at ``position`` (3,): per hand, position + the scene's grasp
    offset of that hand (zero when the scene gives none). Returns (3 n_hands,), metres."""
    position = np.asarray(position, dtype=float)
    if position.shape != (3,):
        raise ValueError(f"an object position has 3 coordinates (x, y, z in metres), got {position.shape}")
    offsets = scene["object"].get("offsets", {})
    return np.concatenate([position + np.array(offsets.get(h, [0.0, 0.0, 0.0]), float) for h in robot.hand_names])


def tasks_root(root=None) -> Path:
    """The folder of task folders: ``root`` if given, else the shipped ``tasks/``."""
    return Path(root) if root is not None else data_dir("tasks")


def available(root=None) -> list[str]:
    """Names of the task folders that hold a scene file."""
    base = tasks_root(root)
    return sorted(p.name for p in base.iterdir() if (p / "scene.toml").is_file())


def load_scene(path) -> dict:
    """Parse and check a scene file."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            scene = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"scene file {path} is not valid TOML: {exc}") from None
    for key in ("name", "object", "keyframes", "goal"):
        if key not in scene:
            raise ValueError(f"scene file {path} lacks the entry {key!r}")
    return scene


def load(name: str, root=None) -> TaskFolder:
    """Load task ``name``: its scene and, when present, its demonstrations.

    Raises
    ------
    ValueError
        Unknown task (the message lists the known ones) or a malformed scene file.
    """
    base = tasks_root(root)
    if not base.is_dir():
        raise ValueError(f"task folder {base} does not exist")
    folder = base / name
    if not (folder / "scene.toml").is_file():
        raise ValueError(f"unknown task {name!r}; known tasks: {', '.join(available(root))}")
    scene = load_scene(folder / "scene.toml")
    demos = DemoSet.load(folder / "demos.npz") if (folder / "demos.npz").is_file() else None
    return TaskFolder(name, folder, scene, demos)

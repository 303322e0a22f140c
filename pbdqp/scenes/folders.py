"""Task folders: ``tasks/<name>/scene.toml`` (the scene) and ``tasks/<name>/demos.npz`` (its demonstrations).

A user adds a task by adding a folder with a scene file (and, optionally, their own recorded
demonstrations saved with :meth:`DemoSet.save`); ``pbdqp teach NAME`` generates synthetic ones.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry.shapes import obstacles_from_scene
from ..kinematics.packages import PREFIX
from ..kinematics.robot import Robot
from ..learning.demos import DemoSet
from ..learning.frames import yaw_transform
from ..util.resources import data_dir

#: The entries a scene's ``[robot]`` table may hold.
ROBOT_KEYS = ("urdf", "joints", "hands", "rest", "package_dirs", "orientation", "orientation_length")


def scene_robot(scene: dict, folder, urdf=None) -> Robot:
    """The robot of a scene's ``[robot]`` table (HOAP-2 when the scene has none).

    ``[robot]`` holds ``urdf`` (relative to the task folder, absolute, or ``package://pkg/path``),
    ``hands`` (the controlled frames), optionally ``joints`` (the joints of θ, in order; default:
    every movable joint), ``rest`` (in the order of the joints), ``package_dirs`` (folders, relative
    to the task folder or absolute, that ``package://`` URIs resolve against), ``orientation`` (the
    hands held in orientation too) and ``orientation_length`` (metres per radian, see
    :meth:`Robot.from_urdf`). ``urdf`` given here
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
    return Robot.from_urdf(path, joints=spec.get("joints"), hands=spec["hands"], rest=spec.get("rest"), package_dirs=dirs,
                           orientation=spec.get("orientation", ()), orientation_length=spec.get("orientation_length"))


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
    def obstacles(self) -> list:
        """The scene's ``[[obstacles]]`` (:func:`pbdqp.geometry.obstacles_from_scene`; none when it has none)."""
        return obstacles_from_scene(self.scene)

    @property
    def robot(self) -> Robot:
        """The scene's robot (:func:`scene_robot`; built once)."""
        if "_robot" not in self.__dict__:
            self.__dict__["_robot"] = scene_robot(self.scene, self.path)
        return self.__dict__["_robot"]


def grasp_points(scene: dict, position, robot, yaw: float = 0.0) -> np.ndarray:
    """o of eq. 1 for an object placed at ``position`` (3,) and turned by ``yaw`` radians about the
    vertical: per hand, position + the scene's grasp offset of that hand (zero when the scene gives
    none) turned with the object. Returns (3 n_hands,), metres."""
    position = np.asarray(position, dtype=float)
    if position.shape != (3,):
        raise ValueError(f"an object position has 3 coordinates (x, y, z in metres), got {position.shape}")
    R = yaw_transform(position, yaw)[:3, :3]
    offsets = scene["object"].get("offsets", {})
    return np.concatenate([position + R @ np.array(offsets.get(h, [0.0, 0.0, 0.0]), float) for h in robot.hand_names])


#: keyframe frames that are not declared under [frames]
BUILTIN_FRAMES = ("object", "world")


def scene_frames(scene: dict) -> dict:
    """The scene's other task frames: ``[frames.NAME]`` tables → name → {"position" (3,), "spread"
    (3,), "yaw_spread" (radians)}; {} when it declares none.

    Raises
    ------
    ValueError
        A frame named "object" or "world", an unknown entry, or a malformed position.
    """
    out = {}
    for name, table in (scene.get("frames") or {}).items():
        if name in BUILTIN_FRAMES or "/" in name:
            raise ValueError(f"scene {scene.get('name')!r}: a frame may not be named {name!r}")
        unknown = sorted(set(table) - {"position", "spread", "yaw_spread"})
        if unknown:
            raise ValueError(f"scene {scene.get('name')!r}: unknown [frames.{name}] entries {unknown}; "
                             "known: position, spread, yaw_spread")
        position = np.asarray(table.get("position", []), float)
        spread = np.asarray(table.get("spread", [0.0, 0.0, 0.0]), float)
        if position.shape != (3,) or spread.shape != (3,):
            raise ValueError(f"scene {scene.get('name')!r}: [frames.{name}] needs position = [x, y, z] (and spread of 3)")
        out[name] = {"position": position, "spread": spread, "yaw_spread": float(table.get("yaw_spread", 0.0))}
    names = set(BUILTIN_FRAMES) | set(out)
    for kf in scene.get("keyframes", []):
        if kf.get("frame", "object") not in names:
            raise ValueError(f"scene {scene.get('name')!r}: a keyframe of hand {kf.get('hand')!r} is in the unknown frame "
                             f"{kf.get('frame')!r}; frames: {sorted(names)}")
    goal_frame = scene.get("goal", {}).get("frame", "world")
    if goal_frame not in names:
        raise ValueError(f"scene {scene.get('name')!r}: [goal] is in the unknown frame {goal_frame!r}; frames: {sorted(names)}")
    return out


def nominal_frames(scene: dict, object_position=None) -> dict:
    """The scene's declared frames at their scene poses, name → (4, 4) (no turn): the default of
    every frame a caller does not give; with ``object_position`` (3,), also the object's frame there,
    unturned."""
    poses = {} if object_position is None else {"object": yaw_transform(object_position)}
    poses.update({name: yaw_transform(f["position"]) for name, f in scene_frames(scene).items()})
    return poses


def frame_pose(values) -> np.ndarray:
    """The pose (4, 4) of [x, y, z] or [x, y, z, yaw] (metres, radians)."""
    v = np.asarray(values, float)
    if v.shape not in ((3,), (4,)):
        raise ValueError(f"a frame is given as [x, y, z] or [x, y, z, yaw], got {list(np.atleast_1d(v))}")
    return yaw_transform(v[:3], float(v[3]) if len(v) == 4 else 0.0)


def evaluation_contexts(scene: dict) -> list[tuple[np.ndarray, dict]]:
    """The scene's test contexts: per ``[test] positions`` entry, (position (3,), frames) with
    frames name → (4, 4): the object's pose (its ``yaws`` entry, default 0) and every declared
    frame's (``[test.frames] NAME`` entries, [x, y, z] or [x, y, z, yaw]; default its nominal pose);
    frames is {} for a scene without task frames."""
    test = scene.get("test", {})
    positions = [np.asarray(p, float) for p in test.get("positions", [])]
    yaws = test.get("yaws", [0.0] * len(positions))
    given = test.get("frames", {})
    declared = nominal_frames(scene)
    for name, values in [("yaws", yaws)] + [(f"frames.{k}", v) for k, v in given.items()]:
        if len(values) != len(positions):
            raise ValueError(f"scene {scene.get('name')!r}: [test] {name} has {len(values)} entries for {len(positions)} positions")
    unknown = sorted(set(given) - set(declared))
    if unknown:
        raise ValueError(f"scene {scene.get('name')!r}: [test.frames] names undeclared frames {unknown}")
    out = []
    for k, p in enumerate(positions):
        if not task_parameterized(scene):
            out.append((p, {}))
            continue
        frames = {"object": yaw_transform(p, float(yaws[k]))}
        for name, pose in declared.items():
            frames[name] = frame_pose(given[name][k]) if name in given else pose
        out.append((p, frames))
    return out


def draw_contexts(scene: dict, rng: np.random.Generator, n: int, fraction: float = 0.8, yaw=None) -> list:
    """n contexts drawn inside the scene's demonstrated spreads: (position (3,), yaw, frames).

    Positions are the object's position plus uniform draws within ``fraction`` of its spread; the
    yaw is uniform within ± fraction × yaw_spread / 2, or, with ``yaw`` = (lo, hi), of magnitude in
    [lo, hi] radians with a random sign (0 for an object that does not turn); frames name → (4, 4)
    holds the object's pose and each ``[frames.NAME]`` drawn the same way ({} for a scene without
    task frames)."""
    obj = scene["object"]
    centre, spread = np.array(obj["position"], float), np.array(obj.get("spread", [0, 0, 0]), float)
    half_turn = float(obj.get("yaw_spread", 0.0)) / 2
    out = []
    for _ in range(int(n)):
        p = centre + rng.uniform(-fraction, fraction, 3) * spread
        if half_turn <= 0:
            a = 0.0
        elif yaw is None:
            a = float(rng.uniform(-fraction, fraction) * half_turn)
        else:
            a = float(rng.choice([-1.0, 1.0]) * rng.uniform(*yaw))
        frames = {}
        if task_parameterized(scene):
            frames["object"] = yaw_transform(p, a)
            for name, f in scene_frames(scene).items():
                turn = rng.uniform(-fraction, fraction) * f["yaw_spread"] / 2
                frames[name] = yaw_transform(f["position"] + rng.uniform(-fraction, fraction, 3) * f["spread"], turn)
        out.append((p, a, frames))
    return out


def task_parameterized(scene: dict) -> bool:
    """Whether the scene's demonstrations carry task frames: the object turns (``[object]
    yaw_spread``) or the scene declares ``[frames]``."""
    return bool(scene_frames(scene)) or float(scene["object"].get("yaw_spread", 0.0)) > 0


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
    scene_frames(scene)  # frames and the keyframes' frames are checked here
    obstacles_from_scene(scene)  # and the obstacles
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

"""``pbdqp import``: recorded demonstrations in, a task folder out (``demos.npz`` and ``scene.toml``).

One pass per file: read the topics asked for (:mod:`.readers`), match the joints onto the robot's
(:mod:`.joints`), the hand state from the gripper (:mod:`.hands`), trim the still periods
(:mod:`.cleaning`), the object of each hand (:mod:`.objects`); then across files, flag the
outliers (:mod:`.outliers`), drop the ones named, resample to T steps
(:meth:`DemoSet.from_recordings`) and write the folder. Nothing is written unless every step
succeeds.
"""

from __future__ import annotations

import multiprocessing as mp
import warnings
import sys
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..learning.demos import DemoSet
from ..util.files import write_text
from . import cleaning, readers
from .hands import Gripper
from .joints import clean_time, joint_columns, parse_renames
from .objects import END, needed_topics, object_point
from .outliers import outliers
from .scene import imported_scene, to_toml
from .streams import JOINT_STATE, RecordingError, listing

#: normalised times at which hand paths are compared for outliers
PATH_SAMPLES = 50
#: files per worker process from which reading in worker processes pays for starting them
SPAWN_FILES = 12


@dataclass
class Imported:
    """One recording after reading and cleaning.

    Attributes
    ----------
    name : str, the file name
    t : (L,) seconds from the start of the kept motion
    theta : (L, n_joints) radians, the robot's joint order
    h : (L, n_hands) 0/1
    x : (L, n_x) hand coordinates
    objects : (3 n_hands,) metres
    trim : cleaning.Trim
    samples : int, the samples in the file's joint-state topic
    notes : list of str (sorted stamps, repeated stamps, gaps)
    cut_travel : (start, end) metres: the hands' largest distance, over the part cut at each end,
        from the sample kept next to it (what trimming removed, as hand motion)
    """

    name: str
    t: np.ndarray
    theta: np.ndarray
    h: np.ndarray
    x: np.ndarray
    objects: np.ndarray
    trim: cleaning.Trim
    samples: int
    notes: list = field(default_factory=list)
    cut_travel: tuple = (0.0, 0.0)


@dataclass
class ImportResult:
    """What :func:`import_recordings` made.

    Attributes
    ----------
    demos : DemoSet, the kept demonstrations resampled to T steps
    scene : dict, the scene written to ``scene.toml``
    recordings : list of Imported, every recording read (dropped ones included)
    flags : dict file name → list of reasons (outliers)
    dropped : list of file names left out (``drop``)
    folder : Path or None, the task folder written
    """

    demos: DemoSet
    scene: dict
    recordings: list
    flags: dict
    dropped: list
    folder: Path | None = None

    def rows(self) -> list[tuple]:
        """The table of the import: file, duration [s], trimmed at start and end [s], samples,
        hand 0's end point (x, y, z) [m], flag."""
        out = []
        for r in self.recordings:
            flag = "; ".join(self.flags.get(r.name, []))
            if r.name in self.dropped:
                flag = "dropped" + (f": {flag}" if flag else "")
            end = r.x[-1, :3]
            out.append((r.name, round(float(r.t[-1]), 2), round(r.trim.still_start, 2), round(r.trim.still_end, 2),
                        round(1e3 * r.cut_travel[0], 2), round(1e3 * r.cut_travel[1], 2), r.samples,
                        f"({end[0]:.3f}, {end[1]:.3f}, {end[2]:.3f})", flag or "-"))
        return out

    HEADERS = ("file", "duration [s]", "trimmed start [s]", "trimmed end [s]", "hand in cut start [mm]",
               "hand in cut end [mm]", "samples", "end point [m]", "flag")


def _object_specs(objects, n_hands: int) -> list:
    """One object spec per hand from ``objects``: "end", "start", a topic, a tf frame, a position
    (3,) or one of these per hand."""
    if isinstance(objects, str):
        return [objects] * n_hands
    items = list(objects)
    if items and all(isinstance(v, (int, float, np.floating, np.integer)) for v in items):
        arr = np.asarray(items, float)
        if arr.size == 3:
            return [arr] * n_hands
        if arr.size == 3 * n_hands:
            return list(arr.reshape(n_hands, 3))
        raise ValueError(f"a fixed object is X Y Z (or X Y Z per hand: {3 * n_hands} numbers), got {arr.size} numbers")
    if len(items) == 1:
        return items * n_hands
    if len(items) != n_hands:
        raise ValueError(f"give one object for every hand or one per hand ({n_hands}), got {len(items)}: {items}")
    return items


def _joint_topic(topics: dict, topic: str | None, where: str) -> str:
    joint_topics = sorted(t for t, m in topics.items() if m == JOINT_STATE)
    if topic is None:
        if len(joint_topics) != 1:
            raise RecordingError(f"{where}: {'no' if not joint_topics else 'several'} sensor_msgs/JointState topics "
                                 f"({', '.join(joint_topics) or 'none'}); name one with --topic. Its topics: {listing(topics)}")
        return joint_topics[0]
    if topic not in topics:
        raise RecordingError(f"{where}: no topic {topic}; its topics: {listing(topics)}")
    if topics[topic] != JOINT_STATE:
        raise RecordingError(f"{where}: topic {topic} is a {topics[topic]}, not a sensor_msgs/JointState")
    return topic


def read_file(path, topic=None, grippers=(), specs=()) -> tuple:
    """Read the topics one recording is imported from: (Recording, the JointState topic).

    A plain function of plain arguments, so that several files can be read in worker processes.
    """
    path = Path(path)
    where = path.name
    chosen = {}

    def select(topics):
        try:
            chosen["joints"] = _joint_topic(topics, topic, where)
            wanted = {chosen["joints"]}
            for g in grippers:
                wanted |= {g.topic(topics)} - {None}
            for s in specs:
                wanted |= needed_topics(s, topics)
        except RecordingError as exc:
            text = str(exc)
            raise RecordingError(text if text.startswith(where) else f"{where}: {text}") from None
        return wanted

    recording = readers.reader_for(path).read(path, select)
    return recording, chosen["joints"]


def clean(recording, joint_topic: str, robot, *, specs, grippers=(), renames=None,
          still_distance=cleaning.STILL_DISTANCE, margin=cleaning.MARGIN, trim=True) -> Imported:
    """θ in the robot's joint order, h, the still periods trimmed and the objects of one recording."""
    where = recording.name
    js = recording.streams[joint_topic]
    if len(js.t) == 0:
        raise RecordingError(f"{where}: the topic {joint_topic} holds no message")
    cols = joint_columns(robot.joint_names, js.names, renames or {}, where)
    t, theta, notes = clean_time(js.t, js.values[:, cols], where)
    if grippers:
        h = np.column_stack([g.closed(recording, joint_topic, t, renames or {}) for g in grippers])
    else:
        h = np.zeros((len(t), robot.n_hands))
    x = robot.hands(theta)
    if trim:  # the hands' positions (metres) judge stillness, the joints second
        cut = cleaning.find_motion(t, theta, h, where, still_distance=still_distance, margin=margin,
                                   x=x[:, :3 * robot.n_hands])
    else:
        if len(t) < 2:
            raise RecordingError(f"{where}: a recording needs at least 2 samples, got {len(t)}")
        cut = cleaning.Trim(0, len(t) - 1, 0.0, 0.0)
    hands = x[:, :3 * robot.n_hands].reshape(len(x), robot.n_hands, 3)
    travel = tuple(float(np.linalg.norm(part - hands[at], axis=-1).max())
                   for part, at in ((hands[:cut.start + 1], cut.start), (hands[cut.stop:], cut.stop)))
    keep = slice(cut.start, cut.stop + 1)
    t, theta, h, x = t[keep], theta[keep], h[keep], x[keep]
    points = []
    for k, spec in enumerate(specs):
        closes = np.flatnonzero(h[:, k] > 0.5)
        when = t[closes[0]] if closes.size else t[0]
        points.append(object_point(spec, recording, when, x[:, 3 * k: 3 * k + 3]))
    return Imported(where, t - t[0], theta, h, x, np.concatenate(points), cut, len(js.t), notes, travel)


def read_one(path, robot, *, topic=None, objects=END, grippers=(), renames=None,
             still_distance=cleaning.STILL_DISTANCE, margin=cleaning.MARGIN, trim=True) -> Imported:
    """Read and clean one recording (see :func:`import_recordings` for the parameters)."""
    specs = _object_specs(objects, robot.n_hands)
    grippers = _grippers(grippers, robot)
    recording, joint_topic = read_file(path, topic, grippers, specs)
    return clean(recording, joint_topic, robot, specs=specs, grippers=grippers, renames=renames,
                 still_distance=still_distance, margin=margin, trim=trim)


def _grippers(grippers, robot) -> list:
    grippers = [g if isinstance(g, Gripper) else Gripper.parse(g) for g in grippers or ()]
    if grippers and len(grippers) != robot.n_hands:
        raise ValueError(f"give one gripper per hand ({robot.n_hands}: {', '.join(robot.hand_names)}), got {len(grippers)}")
    return grippers


def _main_is_importable() -> bool:
    """Whether spawned workers can start: they re-import the main module, which a script file or
    ``python -m`` gives and an interactive session or stdin does not."""
    main = sys.modules.get("__main__")
    if getattr(main, "__spec__", None) is not None:
        return True
    path = getattr(main, "__file__", None)
    return bool(path) and Path(path).is_file()


def _read_all(files, topic, grippers, specs, workers: int, progress, name) -> list:
    """read_file over the files, in ``workers`` processes when there are many (reading is most of an import)."""
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(files), desc=f"reading {name}", unit="file", leave=False)
    try:
        # spawned, not forked: forking a process that runs threads (numpy's BLAS, numba's pool) can
        # deadlock the child; a spawned reader pays one import of pbdqp, worth it from a few files each
        if workers > 1 and len(files) >= SPAWN_FILES * workers and _main_is_importable():
            try:
                with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
                    futures = [pool.submit(read_file, p, topic, grippers, specs) for p in files]
                    out = []
                    for f in futures:
                        out.append(f.result())
                        if bar is not None:
                            bar.update()
                    return out
            except BrokenProcessPool as exc:  # a worker could not start (or died): read them here instead
                warnings.warn(f"the reading processes stopped ({exc}); reading the files in this process",
                              RuntimeWarning, stacklevel=3)
                if bar is not None:
                    bar.reset()
        out = []
        for p in files:
            out.append(read_file(p, topic, grippers, specs))
            if bar is not None:
                bar.update()
        return out
    finally:
        if bar is not None:
            bar.close()


def hand_paths(imported, n_hands: int) -> np.ndarray:
    """(n, PATH_SAMPLES, n_hands, 3) metres: each imported recording's hand positions resampled at
    :data:`PATH_SAMPLES` equally spaced fractions of its duration (what the outlier flags compare)."""
    s = np.linspace(0, 1, PATH_SAMPLES)
    return np.array([np.column_stack([np.interp(s, r.t / r.t[-1], r.x[:, c]) for c in range(3 * n_hands)])
                     for r in imported]).reshape(len(imported), PATH_SAMPLES, n_hands, 3)


def import_recordings(name: str, paths, robot, *, topic=None, objects=END, grippers=(), renames=(), drop=(),
                      tasks=None, T: int = 100, still_distance: float = cleaning.STILL_DISTANCE,
                      margin: float = cleaning.MARGIN, trim: bool = True, robot_table: dict | None = None,
                      write: bool = True, progress: bool = False, workers: int = 1) -> ImportResult:
    """Import recorded demonstrations as a task.

    Parameters
    ----------
    name : str
        The task's name (its folder ``tasks/NAME``).
    paths : sequence of str or Path
        ROS 1 ``.bag`` files, ROS 2 bag folders (``.db3`` or ``.mcap`` storage), ``.mcap`` files,
        ``.csv`` files, or folders of them (every recording inside).
    robot : Robot
        The robot of the recordings; its joints are looked up in the recordings by name.
    topic : str, optional
        The ``sensor_msgs/JointState`` topic (default: the recording's only one).
    objects : "end", "start", topic, tf frame, (3,) metres, or one of these per hand
        The object of each demonstration (:mod:`pbdqp.recordings.objects`). Default "end": reaching.
    grippers : sequence of str, one per hand, optional
        ``NAME[<|>THRESHOLD]`` (:mod:`pbdqp.recordings.hands`); none: the hands never close.
    renames : sequence of "OLD=NEW"
        Recorded joint names that differ from the URDF's.
    drop : sequence of str
        File names to leave out (flagged outliers, usually).
    tasks : folder, optional
        Where the task folder goes (default ``./tasks``).
    T : int
        Steps each demonstration is resampled to.
    still_distance : float, radians
        A joint moving less is still (:mod:`pbdqp.recordings.cleaning`).
    margin : float, seconds
        Stillness kept before the motion's onset and after its end.
    trim : bool
        False keeps every sample (no still-period trimming).
    robot_table : dict, optional
        The scene's ``[robot]`` table (urdf, joints, hands, package_dirs); the rest posture is
        added. Default: the robot's own URDF path, joints and hands.
    write : bool
        Write ``TASKS/NAME/demos.npz`` and ``scene.toml`` (atomically, only if everything succeeded).
    progress : bool
        A progress bar over the files.
    workers : int
        Processes reading the files (default 1: in this process). More are spawned when there are
        at least :data:`SPAWN_FILES` files for each; measured (benchmarks/recordings.py) that pays
        for ROS 2 sqlite3 bags (42 files: 9.7 → 6.8 s on 2 cores) and not for ROS 1 bags, MCAP or
        CSV, whose reading is too quick to cover starting a process.

    Returns
    -------
    ImportResult

    Raises
    ------
    RecordingError
        A file that cannot be imported (the message names it and the problem), fewer than two
        usable recordings, or a ``drop`` that names no recording.
    """
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ValueError(f"a task name is a plain folder name, got {name!r}")
    files = readers.expand(paths)
    if not files:
        raise RecordingError("no recording given")
    names = [p.name for p in files]
    if len(set(names)) != len(names):
        raise RecordingError(f"recordings with the same file name: {sorted({n for n in names if names.count(n) > 1})}")
    unknown = sorted(set(drop) - set(names))
    if unknown:
        raise RecordingError(f"--drop {', '.join(unknown)}: not among the recordings ({', '.join(names)})")
    renames = parse_renames(renames) if not isinstance(renames, dict) else dict(renames)
    specs = _object_specs(objects, robot.n_hands)
    grippers = _grippers(grippers, robot)
    read = _read_all(files, topic, grippers, specs, int(workers), progress, name)
    imported = [clean(rec, joint_topic, robot, specs=specs, grippers=grippers, renames=renames,
                      still_distance=still_distance, margin=margin, trim=trim) for rec, joint_topic in read]
    paths_x = hand_paths(imported, robot.n_hands)
    flags = outliers(names, [r.t[-1] for r in imported], paths_x[:, -1], paths_x)
    kept = [r for r in imported if r.name not in set(drop)]
    if len(kept) < 2:
        raise RecordingError(f"fewer than two usable recordings ({len(kept)} of {len(imported)} after --drop): "
                             "at least 2 demonstrations are needed to learn their variations")
    table = dict(robot_table or {"urdf": str(robot.urdf_path), "joints": list(robot.joint_names),
                                 "hands": list(robot.hand_names)})
    rest = robot.clip(np.median([r.theta[0] for r in kept], axis=0))
    table["rest"] = rest.tolist()
    meta = {"task": name, "source": "recordings", "files": [r.name for r in kept],
            "trimmed": {r.name: [r.trim.still_start, r.trim.still_end] for r in kept},
            "flags": {k: v for k, v in flags.items() if k in {r.name for r in kept}}}
    demos = DemoSet.from_recordings([(r.t, r.theta, r.h) for r in kept], np.array([r.objects for r in kept]), robot,
                                    T=T, meta=meta)
    scene = imported_scene(name, demos, table, [r.name for r in kept])
    result = ImportResult(demos, scene, imported, flags, sorted(set(drop)))
    if write:
        result.folder = write_task(Path(tasks) if tasks is not None else Path("tasks"), name, demos, scene)
    return result


def write_task(root: Path, name: str, demos: DemoSet, scene: dict) -> Path:
    """Write ``root/name/demos.npz`` and ``scene.toml``; the scene last and atomically (a folder
    with a scene is a complete task)."""
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    demos.save(folder / "demos.npz")
    text = to_toml(scene, comment=f"Imported by `pbdqp import` from {len(scene['recordings'])} recordings. "
                                  "Metres, radians, the robot's base frame.")
    write_text(folder / "scene.toml", text)
    return folder

"""Demonstrations (paper IV-A): joint angles θ, hand positions x, hand–object vectors y = x − o, hands h."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..util.checks import finite_array
from ..util.npzio import load_npz, save_npz
from .frames import OBJECT, check_transforms, hand_views, is_rotated, with_orientation_rows

FORMAT_VERSION = 1


def check_same_robot(what: str, record, n_joints: int, n_hands: int, robot, n_x: int | None = None) -> None:
    """Refuse ``robot`` for data made with another one: by the recorded identity when there is one
    (URDF hash, joints, hand frames, hands held in orientation; ``Robot.differences``), and always
    by the joint and hand counts and the length n_x of the hand coordinates (files written before
    robots were recorded have only those). The ValueError says what differs."""
    if robot.n_joints != n_joints or robot.n_hands != n_hands:
        raise ValueError(f"{what} made for {n_joints} joints and {n_hands} hands; "
                         f"the robot has {robot.n_joints} joints and {robot.n_hands} hands")
    if n_x is not None and robot.n_x != n_x:
        raise ValueError(f"{what} made for {(n_x - 3 * n_hands) // 3} hands held in orientation ({n_x} hand "
                         f"coordinates); the robot holds {robot.orientation or 'none'} ({robot.n_x})")
    if record:
        diffs = robot.differences(record)
        if diffs:
            raise ValueError(f"{what} made with another robot: " + "; ".join(diffs))


#: The largest turn (radians) of a hand held in orientation from its reference orientation that
#: demonstrations may hold: beyond it the rotation vector nears ±π, where it jumps.
MAX_TURN = 0.9 * np.pi


def check_turns(x, robot) -> None:
    """Refuse hand coordinates x (..., n_x) whose hands held in orientation turn more than
    :data:`MAX_TURN` from their reference orientations (the hands at the robot's rest posture)."""
    if not robot.orientation:
        return
    phi = np.asarray(x)[..., 3 * robot.n_hands:].reshape(-1, len(robot.orientation), 3) / robot.orientation_length
    turn = np.linalg.norm(phi, axis=-1).max(axis=0)
    for hand, a in zip(robot.orientation, turn):
        if a > MAX_TURN:
            raise ValueError(f"hand {hand!r} turns {np.degrees(a):.0f}° from its orientation at the rest posture (more "
                             f"than {np.degrees(MAX_TURN):.0f}°, where its rotation vector would jump at ±180°): give the "
                             "robot a rest posture that holds the hand closer to the demonstrated orientations")


@dataclass(frozen=True, eq=False, repr=False)
class DemoSet:
    """n demonstrations resampled to T time steps.

    Parameters
    ----------
    t : (T,) array, seconds, strictly increasing
    theta : (n, T, n_joints) joint angles, radians
    x : (n, T, n_x) hand coordinates (forward kinematics of θ, :meth:`Robot.hands`): the hand
        positions (3 n_hands), metres, then the orientation coordinates of the m hands held in
        orientation (3 m, ``n_x = 3 n_hands + 3 m``), x_φ = L Log(R_refᵀ R) in metres
    h : (n, T, n_hands) hand closed (1) or open (0)
    objects : (n, 3 n_hands) object start position o, once per hand (eq. 1), metres
    frames : dict name → (n, 4, 4), optional: the pose (world ← frame) of each task frame in each
        demonstration. ``"object"`` is the object's frame: the per-hand points ``objects`` must
        turn and move with it (they are its origin plus fixed offsets in it); any other name is
        another frame (a goal, a second object). Without frames the object frame is the paper's:
        a translation to o, no rotation.

    The arrays are copied and made read-only; ``y = x − o`` is derived (eq. 1).
    """

    t: np.ndarray
    theta: np.ndarray
    x: np.ndarray
    h: np.ndarray
    objects: np.ndarray
    meta: dict = field(default_factory=dict)
    frames: dict = field(default_factory=dict)

    def __post_init__(self):
        t = finite_array("t", self.t, ndim=1)
        theta = finite_array("theta", self.theta, ndim=3)
        x = finite_array("x", self.x, ndim=3)
        h = finite_array("h", self.h, ndim=3)
        objects = finite_array("objects", self.objects, ndim=2)
        n, T = theta.shape[:2]
        if T < 2:
            raise ValueError(f"demonstrations need at least 2 time steps, got T = {T}")
        if n < 2:
            raise ValueError(f"at least 2 demonstrations are needed to learn variations, got {n}")
        if t.shape != (T,):
            raise ValueError(f"t must have shape ({T},) to match theta {theta.shape}, got {t.shape}")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        if x.shape[:2] != (n, T) or x.shape[2] % 3:
            raise ValueError(f"x must have shape ({n}, {T}, 3 × n_hands (+ 3 per hand held in orientation)), got {x.shape}")
        if h.shape[:2] != (n, T) or h.ndim != 3:
            raise ValueError(f"h must have shape ({n}, {T}, n_hands) (one open/close signal per hand), got {h.shape}")
        n_hands = h.shape[2]
        if not 3 * n_hands <= x.shape[2] <= 6 * n_hands:
            raise ValueError(f"x has {x.shape[2]} coordinates for {n_hands} hands (h); expected 3 per hand "
                             f"and 3 more per hand held in orientation: {3 * n_hands} to {6 * n_hands}")
        if not np.all((h == 0) | (h == 1)):
            raise ValueError("h must hold only 0 (open) and 1 (closed)")
        if objects.shape != (n, 3 * n_hands):
            raise ValueError(f"objects must have shape ({n}, {3 * n_hands}) (the object position once per hand), got {objects.shape}")
        for name, arr in (("t", t), ("theta", theta), ("x", x), ("h", h), ("objects", objects)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "meta", dict(self.meta))
        if not isinstance(self.frames, dict):
            raise ValueError(f"frames must be a dict name → (n, 4, 4) transforms, got {type(self.frames).__name__}")
        frames = {}
        for name, T in self.frames.items():
            if not isinstance(name, str) or not name or "/" in name:
                raise ValueError(f"a frame name must be a non-empty string without '/', got {name!r}")
            T = check_transforms(f"frames[{name!r}]", T, leading=(n,))
            T.setflags(write=False)
            frames[name] = T
        object.__setattr__(self, "frames", frames)
        if OBJECT in frames:
            self.object_offsets()  # the per-hand points must move with the object frame
        if self.n_oriented and any(is_rotated(T[:, :3, :3], 1e-9) for T in frames.values()):
            raise ValueError("hands held in orientation with task frames that turn are not supported: the "
                             "orientation coordinates are taken relative to the robot's reference orientation, "
                             "not to a frame; give frames without rotation (or no orientation)")
        held = self.orientation or []
        if len(held) != self.n_oriented and self.robot:
            raise ValueError(f"x holds orientation coordinates for {self.n_oriented} hands but the recorded robot holds "
                             f"{len(held)} in orientation ({held})")

    # ------------------------------------------------------------------ derived
    def __repr__(self) -> str:
        """A short summary (sizes, duration, task), never the arrays."""
        task = self.meta.get("task")
        named = f", task={task!r}" if task else ""
        if self.robot:
            named += f", robot={self.robot.get('name') or '?'!r}"
        if self.frames:
            named += f", frames={list(self.frames)}"
        if self.n_oriented:
            named += f", orientation={self.orientation or self.n_oriented}"
        return (f"DemoSet(n={self.n}, T={self.T}, joints={self.theta.shape[2]}, hands={self.n_hands}, "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}] s{named})")

    @property
    def n(self) -> int:
        """Number of demonstrations."""
        return self.theta.shape[0]

    @property
    def T(self) -> int:
        """Number of time steps."""
        return self.theta.shape[1]

    @property
    def n_hands(self) -> int:
        """Number of hands."""
        return self.h.shape[2]

    @property
    def n_oriented(self) -> int:
        """Number of hands held in orientation (their coordinates follow the positions in x)."""
        return (self.x.shape[2] - 3 * self.n_hands) // 3

    @property
    def y(self) -> np.ndarray:
        """(n, T, n_x) hand–object vectors y = x − o (eq. 1), metres; the orientation coordinates
        are x's (an object frame without rotation)."""
        return self.x - with_orientation_rows(self.objects, self.x.shape[2])[:, None, :]

    @property
    def frame_names(self) -> list[str]:
        """The task frames: ``"object"`` first, then the others in the order given."""
        return [OBJECT] + [f for f in self.frames if f != OBJECT]

    @property
    def task_parameterized(self) -> bool:
        """Whether these demonstrations call for a task-parameterized skill: a frame besides the
        object's, or an object frame that turns."""
        return any(f != OBJECT for f in self.frames) or (OBJECT in self.frames and is_rotated(self.frames[OBJECT][:, :3, :3]))

    def object_offsets(self) -> np.ndarray:
        """(n_hands, 3) the per-hand object points in the object frame, metres: Rᵀ(o_h − p), the
        same in every demonstration (a ValueError says by how much they differ otherwise); zeros
        without an object frame."""
        if OBJECT not in self.frames:
            return np.zeros((self.n_hands, 3))
        T = self.frames[OBJECT]
        off = hand_views(self.objects, np.tile(T[:, :3, 3], (1, self.n_hands)), T[:, :3, :3]).reshape(self.n, -1, 3)
        spread = float(np.abs(off - off[0]).max())
        if spread > 1e-6:
            raise ValueError(f"the per-hand object points do not turn and move with frames['object']: their "
                             f"offsets in it differ by {1e3 * spread:.3f} mm between demonstrations")
        return off.mean(axis=0)

    def frame_views(self) -> dict[str, np.ndarray]:
        """The hands seen from every task frame, (n, T, 3 n_hands) each, metres: ``"y"`` from the
        object frame (Rᵀ(x_h − o_h), the paper's y = x − o without rotation), ``"y:NAME"`` from
        frame NAME (Rᵀ(x_h − p))."""
        views = {}
        for name in self.frame_names:
            if name == OBJECT:
                R = self.frames[OBJECT][:, :3, :3] if OBJECT in self.frames else np.eye(3)
                views["y"] = hand_views(self.x, with_orientation_rows(self.objects, self.x.shape[2])[:, None, :], R)
            else:
                T = self.frames[name]
                origins = with_orientation_rows(np.tile(T[:, None, :3, 3], (1, 1, self.n_hands)), self.x.shape[2])
                views["y:" + name] = hand_views(self.x, origins, T[:, :3, :3])
        return views

    def variables(self) -> dict[str, np.ndarray]:
        """The continuous variable sets by name: θ, x, y (the paper), and for task-parameterized
        demonstrations the hands seen from each frame in place of y (:meth:`frame_views`)."""
        if self.task_parameterized:
            return {"theta": self.theta, "x": self.x, **self.frame_views()}
        return {"theta": self.theta, "x": self.x, "y": self.y}

    def replace(self, **changes) -> "DemoSet":
        """A new DemoSet with some fields replaced."""
        fields = dict(t=self.t, theta=self.theta, x=self.x, h=self.h, objects=self.objects, meta=self.meta,
                      frames=self.frames)
        fields.update(changes)
        return DemoSet(**fields)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_recordings(cls, recordings, objects, robot, T: int = 100, meta=None, frames=None) -> "DemoSet":
        """Resample raw recordings of different lengths and rates to T steps; x by forward kinematics.

        Parameters
        ----------
        recordings : sequence of (t_k, theta_k, h_k)
            t_k (L_k,) seconds, increasing; theta_k (L_k, n_joints) radians; h_k (L_k, n_hands) in {0, 1}.
        objects : (n, 3 n_hands) object start positions, metres (a (n, 3) array is used for every hand).
        robot : Robot
            Gives x = FK(θ) of the resampled joint angles.
        T : int
            Number of resampled steps, equally spaced over each recording's own duration.
        frames : dict name → (n, 4, 4), optional
            The task frames' poses in each recording (see :class:`DemoSet`).

        Returns
        -------
        DemoSet with ``t`` spanning the mean recorded duration.
        """
        recordings = list(recordings)
        if len(recordings) < 2:
            raise ValueError(f"at least 2 demonstrations are needed, got {len(recordings)}")
        if int(T) != T or T < 2:
            raise ValueError(f"T must be an integer ≥ 2, got {T}")
        T = int(T)
        thetas, hs, durations = [], [], []
        for k, rec in enumerate(recordings):
            try:
                tk, thk, hk = rec
            except (TypeError, ValueError):
                raise ValueError(f"recording {k} must be a (t, theta, h) triple") from None
            tk = finite_array(f"recording {k} t", tk, ndim=1)
            thk = finite_array(f"recording {k} theta", thk, ndim=2)
            hk = finite_array(f"recording {k} h", hk, ndim=2)
            if len(tk) < 2 or thk.shape[0] != len(tk) or hk.shape[0] != len(tk):
                raise ValueError(f"recording {k}: t, theta and h must have the same length ≥ 2, got {len(tk)}, {thk.shape[0]}, {hk.shape[0]}")
            if thk.shape[1] != robot.n_joints:
                raise ValueError(f"recording {k}: theta must have {robot.n_joints} columns, got {thk.shape[1]}")
            if hk.shape[1] != robot.n_hands:
                raise ValueError(f"recording {k}: h must have {robot.n_hands} columns, got {hk.shape[1]}")
            if np.any(np.diff(tk) <= 0):
                raise ValueError(f"recording {k}: t must be strictly increasing")
            s = (tk - tk[0]) / (tk[-1] - tk[0])
            grid = np.linspace(0.0, 1.0, T)
            thetas.append(np.column_stack([np.interp(grid, s, thk[:, j]) for j in range(thk.shape[1])]))
            # binary signals: sample-and-hold (the last recorded value at or before each grid time;
            # a sample within 1e-9 of the duration of a grid time counts as at it: stamps are rounded)
            idx = np.clip(np.searchsorted(s, grid + 1e-9, side="right") - 1, 0, len(s) - 1)
            hs.append(hk[idx])
            durations.append(tk[-1] - tk[0])
        theta = np.stack(thetas)
        x = robot.hands(theta.reshape(-1, robot.n_joints)).reshape(len(recordings), T, -1)
        check_turns(x, robot)
        objects = finite_array("objects", objects, ndim=2)
        if objects.shape == (len(recordings), 3) and robot.n_hands > 1:
            objects = np.tile(objects, (1, robot.n_hands))
        t = np.linspace(0.0, float(np.mean(durations)), T)
        meta = dict(meta or {})
        meta.setdefault("robot", robot.identity())
        return cls(t=t, theta=theta, x=x, h=np.stack(hs), objects=objects, meta=meta, frames=dict(frames or {}))

    @property
    def robot(self) -> dict | None:
        """The recorded identity of the robot (``Robot.identity()``), or None for data without one."""
        return self.meta.get("robot")

    @property
    def orientation(self) -> list[str] | None:
        """The hands the recorded robot holds in orientation ([] for none), or None without a record."""
        return None if not self.robot else list((self.robot.get("orientation") or {}).get("hands", []))

    def check_robot(self, robot) -> None:
        """Raise a ValueError unless ``robot`` is the robot these demonstrations were made with."""
        check_same_robot("these demonstrations were", self.robot, self.theta.shape[2], self.n_hands, robot, self.x.shape[2])

    # ------------------------------------------------------------------ files
    def save(self, path):
        """Save as ``.npz`` (arrays t, theta, x, h, objects, frames/NAME and a JSON metadata string),
        atomically."""
        arrays = dict(t=self.t, theta=self.theta, x=self.x, h=self.h, objects=self.objects)
        arrays.update({"frames/" + name: T for name, T in self.frames.items()})
        return save_npz(path, arrays, {"kind": "DemoSet", "version": FORMAT_VERSION, "meta": self.meta})

    @classmethod
    def load(cls, path) -> "DemoSet":
        """Load a file written by :meth:`save` (never executes pickled code)."""
        arrays, meta = load_npz(path, "DemoSet", FORMAT_VERSION)
        missing = {"t", "theta", "x", "h", "objects"} - set(arrays)
        if missing:
            raise ValueError(f"{path} lacks the arrays {sorted(missing)}")
        frames = {k.removeprefix("frames/"): v for k, v in arrays.items() if k.startswith("frames/")}
        return cls(**{k: arrays[k] for k in ("t", "theta", "x", "h", "objects")}, meta=meta.get("meta", {}), frames=frames)

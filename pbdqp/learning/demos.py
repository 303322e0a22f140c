"""Demonstrations (paper IV-A): joint angles θ, hand positions x, hand–object vectors y = x − o, hands h."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..util.checks import finite_array
from ..util.npzio import load_npz, save_npz

FORMAT_VERSION = 1


def check_same_robot(what: str, record, n_joints: int, n_hands: int, robot) -> None:
    """Refuse ``robot`` for data made with another one: by the recorded identity when there is one
    (URDF hash, joints, hand frames; ``Robot.differences``), else by the joint and hand counts
    (files written before robots were recorded). The ValueError says what differs."""
    if robot.n_joints != n_joints or robot.n_hands != n_hands:
        raise ValueError(f"{what} made for {n_joints} joints and {n_hands} hands; "
                         f"the robot has {robot.n_joints} joints and {robot.n_hands} hands")
    if record:
        diffs = robot.differences(record)
        if diffs:
            raise ValueError(f"{what} made with another robot: " + "; ".join(diffs))


@dataclass(frozen=True, eq=False, repr=False)
class DemoSet:
    """n demonstrations resampled to T time steps.

    Parameters
    ----------
    t : (T,) array, seconds, strictly increasing
    theta : (n, T, n_joints) joint angles, radians
    x : (n, T, 3 n_hands) hand positions, metres (forward kinematics of θ)
    h : (n, T, n_hands) hand closed (1) or open (0)
    objects : (n, 3 n_hands) object start position o, once per hand (eq. 1), metres

    The arrays are copied and made read-only; ``y = x − o`` is derived (eq. 1).
    """

    t: np.ndarray
    theta: np.ndarray
    x: np.ndarray
    h: np.ndarray
    objects: np.ndarray
    meta: dict = field(default_factory=dict)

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
            raise ValueError(f"x must have shape ({n}, {T}, 3 × n_hands), got {x.shape}")
        n_hands = x.shape[2] // 3
        if h.shape != (n, T, n_hands):
            raise ValueError(f"h must have shape ({n}, {T}, {n_hands}) (one open/close signal per hand), got {h.shape}")
        if not np.all((h == 0) | (h == 1)):
            raise ValueError("h must hold only 0 (open) and 1 (closed)")
        if objects.shape != (n, 3 * n_hands):
            raise ValueError(f"objects must have shape ({n}, {3 * n_hands}) (the object position once per hand), got {objects.shape}")
        for name, arr in (("t", t), ("theta", theta), ("x", x), ("h", h), ("objects", objects)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "meta", dict(self.meta))

    # ------------------------------------------------------------------ derived
    def __repr__(self) -> str:
        """A short summary (sizes, duration, task), never the arrays."""
        task = self.meta.get("task")
        named = f", task={task!r}" if task else ""
        if self.robot:
            named += f", robot={self.robot.get('name') or '?'!r}"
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
        return self.x.shape[2] // 3

    @property
    def y(self) -> np.ndarray:
        """(n, T, 3 n_hands) hand–object vectors y = x − o (eq. 1), metres."""
        return self.x - self.objects[:, None, :]

    def variables(self) -> dict[str, np.ndarray]:
        """The continuous variable sets θ, x, y by name."""
        return {"theta": self.theta, "x": self.x, "y": self.y}

    def replace(self, **changes) -> "DemoSet":
        """A new DemoSet with some fields replaced."""
        fields = dict(t=self.t, theta=self.theta, x=self.x, h=self.h, objects=self.objects, meta=self.meta)
        fields.update(changes)
        return DemoSet(**fields)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_recordings(cls, recordings, objects, robot, T: int = 100, meta=None) -> "DemoSet":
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
            # binary signals: sample-and-hold (the last recorded value at or before each grid time)
            idx = np.clip(np.searchsorted(s, grid, side="right") - 1, 0, len(s) - 1)
            hs.append(hk[idx])
            durations.append(tk[-1] - tk[0])
        theta = np.stack(thetas)
        x = robot.hands(theta.reshape(-1, robot.n_joints)).reshape(len(recordings), T, -1)
        objects = finite_array("objects", objects, ndim=2)
        if objects.shape == (len(recordings), 3) and robot.n_hands > 1:
            objects = np.tile(objects, (1, robot.n_hands))
        t = np.linspace(0.0, float(np.mean(durations)), T)
        meta = dict(meta or {})
        meta.setdefault("robot", robot.identity())
        return cls(t=t, theta=theta, x=x, h=np.stack(hs), objects=objects, meta=meta)

    @property
    def robot(self) -> dict | None:
        """The recorded identity of the robot (``Robot.identity()``), or None for data without one."""
        return self.meta.get("robot")

    def check_robot(self, robot) -> None:
        """Raise a ValueError unless ``robot`` is the robot these demonstrations were made with."""
        check_same_robot("these demonstrations were", self.robot, self.theta.shape[2], self.n_hands, robot)

    # ------------------------------------------------------------------ files
    def save(self, path):
        """Save as ``.npz`` (arrays t, theta, x, h, objects and a JSON metadata string), atomically."""
        arrays = dict(t=self.t, theta=self.theta, x=self.x, h=self.h, objects=self.objects)
        return save_npz(path, arrays, {"kind": "DemoSet", "version": FORMAT_VERSION, "meta": self.meta})

    @classmethod
    def load(cls, path) -> "DemoSet":
        """Load a file written by :meth:`save` (never executes pickled code)."""
        arrays, meta = load_npz(path, "DemoSet", FORMAT_VERSION)
        missing = {"t", "theta", "x", "h", "objects"} - set(arrays)
        if missing:
            raise ValueError(f"{path} lacks the arrays {sorted(missing)}")
        return cls(**{k: arrays[k] for k in ("t", "theta", "x", "h", "objects")}, meta=meta.get("meta", {}))

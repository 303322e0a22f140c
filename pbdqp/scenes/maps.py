"""Cost maps over object positions (paper Figs. 9, 11, 13) and left/right controller selection."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..control.batch import reproduce_batch
from ..util.npzio import save_npz
from ..learning.frames import yaw_transform
from .folders import grasp_points, nominal_frames


@dataclass
class CostMap:
    """Mean H of a skill for every object position of a grid (xs × ys at height z), metres."""

    xs: np.ndarray
    ys: np.ndarray
    z: float
    H: np.ndarray  # (len(xs), len(ys))

    def save(self, path, **extra):
        """Save as ``.npz`` (xs, ys, H and any extra arrays), atomically."""
        arrays = {"xs": self.xs, "ys": self.ys, "H": self.H}
        arrays.update(extra)
        return save_npz(path, arrays, {"kind": "CostMap", "version": 1, "z": self.z})


def memory_needed(n: int, T: int, n_joints: int, n_x: int) -> int:
    """Bytes an n × n cost map holds at once: θ, x, y and H of every rollout (T steps; n_x hand
    coordinates), twice over for the working copies of a step."""
    per_step = n_joints + 2 * n_x + 1
    return 2 * 8 * int(n) ** 2 * int(T) * per_step


def physical_memory() -> int:
    """This machine's physical memory in bytes (0 when the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0


def check_grid(n, T: int, robot, fraction: float = 0.5) -> None:
    """Refuse a grid that is not an integer ≥ 2 or whose rollouts would need more than ``fraction``
    of the physical memory, before anything is allocated (ValueError naming the sizes)."""
    if int(n) != n or n < 2:
        raise ValueError(f"the grid needs at least 2 points per side, got {n}")
    need, have = memory_needed(n, T, robot.n_joints, robot.n_x), physical_memory()
    if have and need > fraction * have:
        raise ValueError(f"a {int(n)} × {int(n)} grid ({int(n) ** 2:,} rollouts of {T} steps) needs about "
                         f"{_human(need)} of memory; this machine has {_human(have)}: choose a smaller grid")


def _human(size: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if size < 1024 or unit == "PiB":
            return f"{size:.3g} {unit}"
        size /= 1024
    return f"{size:.3g} EiB"


def grid(scene: dict, n: int):
    """The scene's map region as n × n object positions: xs (n,), ys (n,), positions (n·n, 3)."""
    if int(n) != n or n < 2:
        raise ValueError(f"the grid needs at least 2 points per side, got {n}")
    m = scene.get("map")
    if not m:
        raise ValueError(f"scene {scene.get('name')!r} has no [map] region")
    xs = np.linspace(*m["x"], int(n))
    ys = np.linspace(*m["y"], int(n))
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    positions = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, float(m.get("z", 0.0)))])
    return xs, ys, positions


def cost_map(skill, robot, scene: dict, n: int = 40, progress: bool = True, yaw: float = 0.0, frames=None,
             **reproduce_kwargs) -> CostMap:
    """Mean H for an n × n grid of object positions over the scene's map region (the grid is
    checked against the memory first, :func:`check_grid`).

    For a task-parameterized skill: the object turned by ``yaw`` radians at every grid point, and
    ``frames`` name → (4, 4) the other frames' poses, the same for the whole grid (default: their
    scene poses).

    The reproductions run on the paper's clock (``phase=False``, unless given): a map compares the
    skills' mean H over the same T steps (a paced reproduction's waiting would add steps of its own)."""
    reproduce_kwargs.setdefault("phase", False)
    check_grid(n, skill.T, robot)
    xs, ys, positions = grid(scene, n)
    objects = np.array([grasp_points(scene, p, robot, yaw=yaw) for p in positions])
    if skill.frames is not None:
        poses = nominal_frames(scene)
        poses.update(frames or {})
        batch_frames = {"object": np.stack([yaw_transform(p, yaw) for p in positions])}
        batch_frames.update({name: np.tile(np.asarray(T, float), (len(positions), 1, 1)) for name, T in poses.items()})
        reproduce_kwargs["frames"] = batch_frames
    elif yaw or frames:
        raise ValueError("the skill was learned without task frames: a map takes no yaw or frames")
    batch = reproduce_batch(skill, robot, objects, progress=progress, **reproduce_kwargs)
    return CostMap(xs, ys, float(scene["map"].get("z", 0.0)), batch.H.mean(axis=1).reshape(len(xs), len(ys)))


def selection(left: CostMap, right: CostMap) -> np.ndarray:
    """Boolean (len(xs), len(ys)): True where the left-arm skill has the lower mean H."""
    if left.H.shape != right.H.shape or not (np.allclose(left.xs, right.xs) and np.allclose(left.ys, right.ys)):
        raise ValueError("the two cost maps must cover the same grid")
    return left.H < right.H


def boundary_y(xs, ys, left_better) -> np.ndarray:
    """Per x of the grid, the y at which the selection switches from right (y < boundary) to left,
    by linear interpolation between the grid points on either side; NaN where it does not switch."""
    out = np.full(len(xs), np.nan)
    for i in range(len(xs)):
        row = left_better[i]
        switch = np.flatnonzero(np.diff(row.astype(int)) != 0)
        if switch.size:
            j = switch[0]
            out[i] = 0.5 * (ys[j] + ys[j + 1])
    return out

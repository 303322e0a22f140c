"""Cost maps over object positions (paper Figs. 9, 11, 13) and left/right controller selection."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.batch import reproduce_batch
from ..util.npzio import save_npz
from .folders import grasp_points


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


def cost_map(skill, robot, scene: dict, n: int = 40, progress: bool = True, **reproduce_kwargs) -> CostMap:
    """Mean H for an n × n grid of object positions over the scene's map region."""
    xs, ys, positions = grid(scene, n)
    objects = np.array([grasp_points(scene, p, robot) for p in positions])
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

"""Task frames: where a demonstration's object, goal, ... were, and the hands seen from them.

A frame's pose is a 4×4 homogeneous transform, world ← frame: its rotation R (3, 3) and its
origin p (3,). A hand at x (world) is at Rᵀ(x − p) in the frame. The paper's y = x − o is the
object frame without rotation; task-parameterized skills (Calinon, "A tutorial on task-parameterized
movement learning and retrieval", 2016) see every hand from every frame and, at reproduction, map
each frame's Gaussians through the frame's new pose and multiply them.
"""

from __future__ import annotations

import numpy as np

from ..util.checks import finite_array

#: The frame the paper's y = x − o is taken in.
OBJECT = "object"


def check_transforms(name: str, value, leading=None) -> np.ndarray:
    """A copy of ``value`` checked as homogeneous transforms (..., 4, 4): finite, last row
    [0, 0, 0, 1], a rotation block with RᵀR = I (to 1e-6) and det R = +1.

    leading : the expected leading shape (e.g. (n,)); None: any."""
    T = finite_array(name, value)
    if T.shape[-2:] != (4, 4) or (leading is not None and T.shape[:-2] != tuple(leading)):
        want = "(..., 4, 4)" if leading is None else str(tuple(leading) + (4, 4))
        raise ValueError(f"{name} must be homogeneous transforms of shape {want}, got {T.shape}")
    if not np.allclose(T[..., 3, :], [0.0, 0.0, 0.0, 1.0], atol=1e-12):
        raise ValueError(f"{name}: the last row of a homogeneous transform is [0, 0, 0, 1]")
    R = T[..., :3, :3]
    if np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(initial=0.0) > 1e-6 or np.any(np.linalg.det(R) <= 0):
        raise ValueError(f"{name}: the upper-left 3×3 block must be a rotation (orthonormal, determinant +1)")
    return T.copy()


def yaw_transform(position, yaw: float = 0.0) -> np.ndarray:
    """The pose (4, 4) of a frame at ``position`` (3,) metres turned by ``yaw`` radians about the
    vertical (z) axis."""
    p = finite_array("position", position, ndim=1)
    if p.shape != (3,):
        raise ValueError(f"a frame's position has 3 coordinates (metres), got {p.shape}")
    if not np.isfinite(yaw):
        raise ValueError(f"yaw must be finite, got {yaw}")
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = p
    return T


def yaw_of(T) -> float:
    """The rotation about z of a pose (4, 4), radians (its heading: atan2(R₁₀, R₀₀))."""
    return float(np.arctan2(T[1, 0], T[0, 0]))


def is_rotated(R, tol: float = 1e-12) -> bool:
    """Whether any of the rotations R (..., 3, 3) differs from the identity."""
    return bool(np.abs(np.asarray(R) - np.eye(3)).max(initial=0.0) > tol)


def hand_views(x, origins, R) -> np.ndarray:
    """Every hand seen from one frame: Rᵀ(x_h − o_h) per hand.

    x : (..., 3 n_hands) metres; origins : the frame's origin for each hand, broadcast against x;
    R : (L..., 3, 3) the frame's rotation, L a prefix of x's leading axes (e.g. one rotation per
    demonstration for x (n, T, 3h)). Returns (..., 3 n_hands).
    """
    d = np.asarray(x, float) - np.asarray(origins, float)
    lead = d.shape[:-1]
    R = np.asarray(R, float)
    L = R.shape[:-2]
    if lead[:len(L)] != L:
        raise ValueError(f"rotations {R.shape} do not match the leading axes of {d.shape}")
    R = R.reshape(L + (1,) * (len(lead) - len(L)) + (1, 3, 3))
    blocks = d.reshape(lead + (-1, 3))
    return np.einsum("...ba,...b->...a", R, blocks).reshape(d.shape)


def with_orientation_rows(points, n_x: int) -> np.ndarray:
    """The origins (..., n_x) of y = x − o for hand coordinates of length n_x from per-hand points
    (..., 3 n_hands): the orientation coordinates that follow the positions have no origin (0)."""
    points = np.asarray(points, float)
    extra = n_x - points.shape[-1]
    if extra == 0:
        return points
    return np.concatenate([points, np.zeros(points.shape[:-1] + (extra,))], axis=-1)


def rotate_hands(R, v) -> np.ndarray:
    """R v_h for each hand block of v (3 n_hands, ...) (rows in hand blocks, any trailing axes):
    the rotation of a frame applied to per-hand vectors or to the rows of a basis."""
    v = np.asarray(v, float)
    blocks = v.reshape((-1, 3) + v.shape[1:])
    return np.einsum("ab,hb...->ha...", np.asarray(R, float), blocks).reshape(v.shape)

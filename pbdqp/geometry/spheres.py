"""Balls that contain a collision body: the robot's model in the compiled controller.

A body's surface is given as triangles (a mesh as it is; a box, cylinder or capsule as the
triangles of a solid that contains it: its faces, a prism circumscribed about the cylinder). The
triangles are split until no edge is longer than ``edge``, gathered into clusters by k-means on
their centroids, and every cluster gets the smallest ball about its points' bounding-box centre that
holds all its triangles' corners. A ball is convex, so it holds each of its triangles whole: the
balls together cover the body's surface, and the distance from the balls to anything outside them
is never more than the distance from the body (the model can only be more cautious than the mesh).
"""

from __future__ import annotations

import hashlib

import coal
import numpy as np

#: metres: the fitted balls' spacing (about one ball per ``SPACING`` of a body's extent)
SPACING = 0.04
#: at most this many balls per body
MAX_BALLS = 16
#: the most fits kept in a process (:func:`fit` answers a surface it has fitted from its record)
KEPT_FITS = 512

_FITTED: dict = {}


def box_triangles(half) -> tuple[np.ndarray, np.ndarray]:
    """The 8 corners (8, 3) and 12 triangles (12, 3) of a box of half extents ``half`` centred at 0."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * np.asarray(half, float)
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = np.array([t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))], dtype=np.int64)
    return corners, tris


def prism_triangles(radius: float, half_length: float, sides: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A prism about the z axis circumscribed about the cylinder (radius, half length): its corners
    and triangles (sides, top and bottom fans); it contains the cylinder."""
    outer = radius / np.cos(np.pi / sides)
    a = 2 * np.pi * (np.arange(sides) + 0.5) / sides
    ring = np.column_stack([outer * np.cos(a), outer * np.sin(a)])
    corners = np.vstack([np.column_stack([ring, np.full(sides, -half_length)]), np.column_stack([ring, np.full(sides, half_length)]),
                         [[0, 0, -half_length], [0, 0, half_length]]])
    tris = []
    for i in range(sides):
        k = (i + 1) % sides
        tris += [(i, k, sides + k), (i, sides + k, sides + i), (2 * sides, k, i), (2 * sides + 1, sides + i, sides + k)]
    return corners, np.array(tris, dtype=np.int64)


def surface(geometry) -> tuple[np.ndarray, np.ndarray] | None:
    """(corners (V, 3), triangles (F, 3) int) of a surface that encloses a coal geometry, in its own
    frame, or None for a ball (:func:`fit` keeps it as it is).

    Raises
    ------
    ValueError
        A geometry type with no enclosing surface here (named).
    """
    if isinstance(geometry, coal.Sphere):
        return None
    if isinstance(geometry, coal.Box):
        return box_triangles(geometry.halfSide)
    if isinstance(geometry, coal.Capsule):  # a cylinder as long as the capsule with its caps
        return prism_triangles(geometry.radius, geometry.halfLength + geometry.radius)
    if isinstance(geometry, coal.Cylinder):
        return prism_triangles(geometry.radius, geometry.halfLength)
    if isinstance(geometry, coal.BVHModelBase):
        vertices = np.array(geometry.vertices(), dtype=float).reshape(-1, 3)
        tris = np.array([[geometry.tri_indices(i)[k] for k in range(3)] for i in range(geometry.num_tris)], dtype=np.int64)
        if not len(tris):
            raise ValueError("a collision mesh has no triangles")
        return vertices, tris
    raise ValueError(f"no ball model for a collision geometry of type {type(geometry).__name__}")


def split(corners, tris, edge: float) -> np.ndarray:
    """The triangles as corner coordinates (F', 3, 3), each split at its edges' midpoints (into
    four) until no edge is longer than ``edge`` metres; they cover the same surface."""
    todo = [corners[tris]]
    out = []
    while todo:
        T = todo.pop()
        longest = np.max(np.linalg.norm(T - np.roll(T, 1, axis=1), axis=2), axis=1)
        out.append(T[longest <= edge])
        big = T[longest > edge]
        if len(big):
            a, b, c = big[:, 0], big[:, 1], big[:, 2]
            ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
            todo.append(np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))]))
    return np.concatenate(out)


def box_centre(points) -> np.ndarray:
    """The centre (3,) of the axis-aligned bounding box of ``points`` (N, 3)."""
    return (points.min(axis=0) + points.max(axis=0)) / 2


def nearest(points, centres) -> np.ndarray:
    """The index (N,) of the nearest of ``centres`` (k, 3) to each of ``points`` (N, 3): the least
    squared distance (x − c_x)² + (y − c_y)² + (z − c_z)², summed in that order (the first centre
    of a tie)."""
    d = (points[:, 0, None] - centres[None, :, 0]) ** 2
    d += (points[:, 1, None] - centres[None, :, 1]) ** 2
    d += (points[:, 2, None] - centres[None, :, 2]) ** 2
    return np.argmin(d, axis=1)


def cluster_boxes(low, high, label, centres) -> np.ndarray:
    """The bounding-box centre (k, 3) of each cluster's points, from the boxes (low (N, 3), high
    (N, 3)) of the members ``label`` (N,) gathers (:func:`box_centre` of all their points: the
    same minima and maxima); ``centres`` (k, 3) where a cluster has no member."""
    order = np.argsort(label, kind="stable")
    counts = np.bincount(label, minlength=len(centres))
    filled = np.flatnonzero(counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])[filled]
    out = centres.copy()
    out[filled] = (np.minimum.reduceat(low[order], starts) + np.maximum.reduceat(high[order], starts)) / 2
    return out


def fit(geometry, placement=None, spacing: float = SPACING, max_balls: int = MAX_BALLS) -> tuple[np.ndarray, np.ndarray]:
    """Balls that together contain the surface of a coal geometry (module docstring).

    Parameters
    ----------
    geometry : coal geometry (mesh, box, cylinder, capsule or sphere)
    placement : (4, 4) homogeneous transform of the geometry in the frame the balls are given in
        (default identity)
    spacing : metres, about one ball per this much of the body's largest extent
    max_balls : int, at most this many balls

    Returns
    -------
    centres : (k, 3) metres; radii : (k,) metres
    """
    M = np.eye(4) if placement is None else np.asarray(placement, float)
    found = surface(geometry)
    if found is None:
        return M[:3, 3][None].copy(), np.array([float(geometry.radius)])
    corners, tris = found
    key = fit_key(corners, tris, M, spacing, max_balls)
    if key in _FITTED:  # the same surface, placement and parameters: the same balls (fit is deterministic)
        centres, radii = _FITTED[key]
        return centres.copy(), radii.copy()
    centres, radii = fit_surface(corners, tris, M, spacing, max_balls)
    if len(_FITTED) >= KEPT_FITS:
        _FITTED.pop(next(iter(_FITTED)))
    _FITTED[key] = (centres.copy(), radii.copy())
    return centres, radii


def fit_key(corners, tris, M, spacing, max_balls) -> bytes:
    """A digest of everything :func:`fit_surface` reads: the corners, the triangles, the placement
    and the parameters, with the arrays' shapes and types (a robot built again in one process, e.g.
    one ``pbdqp run`` after another, fits its meshes once: 1.4 s for the Panda's 17 bodies)."""
    head = repr((corners.shape, corners.dtype.str, tris.shape, tris.dtype.str, float(spacing), int(max_balls))).encode()
    digest = hashlib.blake2b(head, digest_size=32)
    for a in (corners, tris, M):
        digest.update(np.ascontiguousarray(a).tobytes())
    return digest.digest()


def fit_surface(corners, tris, M, spacing: float, max_balls: int) -> tuple[np.ndarray, np.ndarray]:
    """The balls of :func:`fit` for the surface's corners (V, 3) and triangles (F, 3) (corner
    indices) placed by M (4, 4)."""
    corners = corners @ M[:3, :3].T + M[:3, 3]
    extent = float(np.max(corners.max(axis=0) - corners.min(axis=0)))
    k = int(min(max_balls, max(1, np.ceil(extent / spacing))))
    T = split(corners, tris, max(extent / (2 * k), 1e-3))
    mid = T.mean(axis=1)
    low, high = T.min(axis=1), T.max(axis=1)  # each triangle's box: a cluster's box is the box of its triangles' boxes
    # k-means from centres spread along the principal axis (deterministic)
    mean = mid.mean(axis=0)
    axis = np.linalg.svd(mid - mean, full_matrices=False)[2][0]
    s = (mid - mean) @ axis
    centres = mean + np.outer(np.quantile(s, (np.arange(k) + 0.5) / k), axis)
    for _ in range(20):
        moved = cluster_boxes(low, high, nearest(mid, centres), centres)
        if np.allclose(moved, centres, atol=1e-6):
            break
        centres = moved
    label = nearest(mid, centres)
    out_c, out_r = [], []
    for c in range(k):
        pts = T[label == c].reshape(-1, 3)
        if not len(pts):
            continue
        centre = box_centre(pts)
        out_c.append(centre)
        out_r.append(float(np.sqrt(((pts - centre) ** 2).sum(axis=1)).max()) * (1 + 1e-9) + 1e-9)
    return np.array(out_c), np.array(out_r)

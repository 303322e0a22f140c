"""Obstacles: primitive shapes placed in the world (a scene's ``[[obstacles]]``).

Every obstacle gives the same three things: its coal geometry and placement (the exact distances of
the Python path and of the tests), the row of numbers the compiled distance of
:mod:`pbdqp.geometry.distance` reads (``KIND`` and ``params``), and the dictionary it was read from
(:meth:`Obstacle.to_dict`). Metres and radians, the robot's base (world) frame, z up.

``params`` (15,): the position (3), the rotation world ← shape row by row (9), then three sizes:
a box's half extents; a sphere's radius; a capsule's radius and half length (its axis the
rotation's z); a plane's position is a point of its surface and the rotation's z its normal,
pointing out of the solid (a table top: the solid below, normal up).
"""

from __future__ import annotations

import coal
import numpy as np

from ..util.checks import finite_array

#: the kinds of the compiled distance
BOX, SPHERE, CAPSULE, PLANE = 0, 1, 2, 3


def _vector(name, value, shape=(3,)):
    out = finite_array(name, value, ndim=len(shape))
    if out.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {out.shape}")
    return out


def _positive(name, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number of metres")
    return value


def yaw_rotation(yaw: float) -> np.ndarray:
    """Rot(z, yaw) (3, 3)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_to(axis) -> np.ndarray:
    """A rotation whose z column is the unit vector ``axis`` (3,) (the others completing a right-handed frame)."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


class Obstacle:
    """Base class: a primitive at ``position`` (3,) with rotation ``rotation`` (3, 3), world ← shape."""

    kind = -1
    shape = "obstacle"

    def __init__(self, position, rotation=None, name: str | None = None):
        self.position = _vector("position", position)
        self.rotation = np.eye(3) if rotation is None else _vector("rotation", rotation, (3, 3))
        self.name = name or self.shape

    def sizes(self) -> tuple[float, float, float]:
        """The three sizes of ``params`` (module docstring)."""
        raise NotImplementedError

    @property
    def params(self) -> np.ndarray:
        """(15,) the numbers of the compiled distance (module docstring)."""
        return np.concatenate([self.position, self.rotation.reshape(9), self.sizes()])

    def coal(self):
        """(coal geometry, coal.Transform3s world ← shape): the same solid for coal."""
        raise NotImplementedError

    def to_dict(self) -> dict:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.to_dict().items() if k != 'shape')})"


class Box(Obstacle):
    """A box of full extents ``size`` (3,) centred at ``position``, turned by ``yaw`` about z
    (radians), or by ``rotation`` (3, 3) world ← box when given (a box set down tilted)."""

    kind, shape = BOX, "box"

    def __init__(self, position, size, yaw: float = 0.0, name: str | None = None, rotation=None):
        self.size = _vector("size", size)
        if np.any(self.size <= 0):
            raise ValueError(f"a box's size must be three positive extents in metres, got {self.size.tolist()}")
        self.yaw = float(yaw)
        if rotation is not None:
            if self.yaw != 0.0:
                raise ValueError("a box is turned by yaw or by rotation, not both")
            rotation = _vector("rotation", rotation, (3, 3))
            if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
                raise ValueError("a box's rotation must be a rotation matrix (orthonormal, determinant 1)")
        self.turned = rotation is not None
        super().__init__(position, yaw_rotation(self.yaw) if rotation is None else rotation, name)

    def sizes(self):
        return tuple(self.size / 2.0)

    def coal(self):
        return coal.Box(*self.size), coal.Transform3s(self.rotation, self.position)

    def to_dict(self):
        out = {"shape": "box", "name": self.name, "position": self.position.tolist(), "size": self.size.tolist()}
        return {**out, "rotation": self.rotation.tolist()} if self.turned else {**out, "yaw": self.yaw}


class Sphere(Obstacle):
    """A ball of ``radius`` centred at ``position``."""

    kind, shape = SPHERE, "sphere"

    def __init__(self, position, radius: float, name: str | None = None):
        self.radius = _positive("a sphere's radius", radius)
        super().__init__(position, None, name)

    def sizes(self):
        return self.radius, 0.0, 0.0

    def coal(self):
        return coal.Sphere(self.radius), coal.Transform3s(self.rotation, self.position)

    def to_dict(self):
        return {"shape": "sphere", "name": self.name, "position": self.position.tolist(), "radius": self.radius}


class Capsule(Obstacle):
    """All points within ``radius`` of the segment from ``start`` to ``end`` (3,) each (a pole, a bar)."""

    kind, shape = CAPSULE, "capsule"

    def __init__(self, start, end, radius: float, name: str | None = None):
        self.start, self.end = _vector("start", start), _vector("end", end)
        self.radius = _positive("a capsule's radius", radius)
        axis = self.end - self.start
        self.length = float(np.linalg.norm(axis))
        if not self.length > 0:
            raise ValueError("a capsule's start and end must differ (use a sphere for a point)")
        super().__init__((self.start + self.end) / 2.0, rotation_to(axis), name)

    def sizes(self):
        return self.radius, self.length / 2.0, 0.0

    def coal(self):
        return coal.Capsule(self.radius, self.length), coal.Transform3s(self.rotation, self.position)

    def to_dict(self):
        return {"shape": "capsule", "name": self.name, "start": self.start.tolist(), "end": self.end.tolist(), "radius": self.radius}


class Plane(Obstacle):
    """The half-space below a plane through ``position`` with unit ``normal`` (default up): a table
    top or a floor. Points on the normal's side are free."""

    kind, shape = PLANE, "plane"

    def __init__(self, position, normal=(0.0, 0.0, 1.0), name: str | None = None):
        normal = _vector("normal", normal)
        if not np.linalg.norm(normal) > 0:
            raise ValueError("a plane's normal must be a non-zero 3-vector")
        self.normal = normal / np.linalg.norm(normal)
        super().__init__(position, rotation_to(self.normal), name)

    def sizes(self):
        return 0.0, 0.0, 0.0

    def coal(self):
        return coal.Halfspace(self.normal, float(self.normal @ self.position)), coal.Transform3s()

    def to_dict(self):
        return {"shape": "plane", "name": self.name, "position": self.position.tolist(), "normal": self.normal.tolist()}


SHAPES = {"box": (Box, {"position", "size"}, {"yaw", "name", "rotation"}),
          "sphere": (Sphere, {"position", "radius"}, {"name"}),
          "capsule": (Capsule, {"start", "end", "radius"}, {"name"}),
          "plane": (Plane, {"position"}, {"normal", "name"})}


def obstacle(entry: dict, where: str = "obstacle") -> Obstacle:
    """The obstacle an ``[[obstacles]]`` entry describes: ``shape`` = "box" (``position``, ``size``,
    optional ``yaw``), "sphere" (``position``, ``radius``), "capsule" (``start``, ``end``,
    ``radius``) or "plane" (``position``, optional ``normal``); optional ``name``.

    Raises
    ------
    ValueError
        An unknown shape, a missing or unknown (misspelled) key, or a bad value; the message names
        ``where`` and the key.
    """
    if not isinstance(entry, dict):
        raise ValueError(f"{where} must be a table of keys, got {type(entry).__name__}")
    shape = entry.get("shape")
    if shape not in SHAPES:
        raise ValueError(f"{where}: shape must be one of {sorted(SHAPES)}, got {shape!r}")
    cls, required, optional = SHAPES[shape]
    keys = set(entry) - {"shape"}
    missing, unknown = required - keys, keys - required - optional
    if missing:
        raise ValueError(f"{where}: a {shape} needs {', '.join(sorted(missing))}")
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} for a {shape}; it takes "
                         f"{', '.join(sorted(required | optional))}")
    try:
        return cls(**{k: v for k, v in entry.items() if k != "shape"})
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def obstacles_from_scene(scene: dict) -> list[Obstacle]:
    """The obstacles of a parsed scene's ``[[obstacles]]`` list (none when it has none), named
    ``obstacle 1``, … unless named."""
    entries = scene.get("obstacles", [])
    if not isinstance(entries, list):
        raise ValueError(f"scene {scene.get('name')!r}: obstacles must be a list of [[obstacles]] tables")
    out = []
    for i, entry in enumerate(entries):
        ob = obstacle(entry, f"scene {scene.get('name')!r}, obstacle {i + 1}")
        if "name" not in entry:
            ob.name = f"obstacle {i + 1}"
        out.append(ob)
    return out

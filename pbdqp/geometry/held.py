"""A held object: the solid a hand carries from the grasp's closing to its opening.

While it is held the object is part of the robot for the distance constraints (what a planner of
the field calls an attached collision object, MoveIt's): its solid sits rigidly in the hand's frame,
its fitted balls join the hand's in :class:`pbdqp.qp.Collisions`' rows, and its clearance to the
obstacles is measured with coal on its own shape. Before the closing and after the opening it is
not on the hand (it rests where it was picked up, then where it was put down).

Sizes in metres: a box's full extents (3,) in the hand's axes, a cylinder's radius and height (its
axis the hand's z, the approach axis of a top grasp), a sphere's radius. Its centre sits at
``offset`` (3,) in the hand's frame: 0, the grasp point at the object's centre.
"""

from __future__ import annotations

import coal
import numpy as np

from ..util.checks import finite_array
from .shapes import Box, Capsule, Sphere

SHAPES = {"box": 3, "cylinder": 2, "sphere": 1}  # shape → the number of sizes it takes


class HeldObject:
    """A solid carried by one hand during a window of skill steps.

    Parameters
    ----------
    shape : "box", "cylinder" or "sphere"
    size : box (3,) full extents; cylinder (radius, height); sphere (radius,) — metres
    hand : str, the hand (a URDF frame of the robot's ``hands``) that holds it
    offset : (3,) its centre in the hand's frame, metres (default 0: the grasp point is its centre)
    window : (first, stop): it is held at skill steps first ≤ j < stop (:func:`grasp_window` reads
        them from a skill's gripper commands); None: held at every step
    rests : bool (default False), where it is put down it stays, an obstacle the arm keeps clear
        of after its release (:meth:`pbdqp.qp.Collisions.put_down`; a scene's ``[object]``
        ``rests = true``)

    Raises
    ------
    ValueError
        An unknown shape, a size of the wrong length or not positive, an offset not (3,).
    """

    def __init__(self, shape: str, size, hand: str, offset=(0.0, 0.0, 0.0), window=None, rests: bool = False):
        if shape not in SHAPES:
            raise ValueError(f"a held object's shape is one of {', '.join(SHAPES)}, got {shape!r}")
        size = finite_array("size", np.atleast_1d(np.asarray(size, float)), ndim=1)
        if size.shape != (SHAPES[shape],) or not np.all(size > 0):
            what = {"box": "its full extents (3,)", "cylinder": "(radius, height)", "sphere": "(radius,)"}[shape]
            raise ValueError(f"a held {shape}'s size is {what}, positive metres; got {size.tolist()}")
        offset = finite_array("offset", offset, ndim=1)
        if offset.shape != (3,):
            raise ValueError(f"a held object's offset is its centre (3,) in the hand's frame, got shape {offset.shape}")
        if window is not None:
            first, stop = (int(v) for v in window)
            if not 0 <= first < stop:
                raise ValueError(f"a held object's window is (first, stop) skill steps with 0 ≤ first < stop, got {window}")
            window = (first, stop)
        if not isinstance(rests, (bool, np.bool_)):
            raise ValueError(f"a held object's rests is true or false, got {rests!r}")
        self.shape, self.size, self.hand, self.offset, self.window = shape, size, str(hand), offset, window
        self.rests = bool(rests)
        self.name = f"held {shape}"

    def coal(self):
        """The object's coal geometry, centred at its own origin (a cylinder's axis its z)."""
        if self.shape == "box":
            return coal.Box(*self.size)
        if self.shape == "cylinder":
            return coal.Cylinder(float(self.size[0]), float(self.size[1]))
        return coal.Sphere(float(self.size[0]))

    def placement(self) -> np.ndarray:
        """(4, 4) the object's pose in the hand's frame (hand ← object): its centre at ``offset``, its
        axes the hand's."""
        M = np.eye(4)
        M[:3, 3] = self.offset
        return M

    def put_down_at(self, hand_pose):
        """The object as an obstacle where the hand at ``hand_pose`` (4, 4), world ← hand, lets go of
        it: a box turned as the hand held it, a sphere, or a cylinder as the capsule around it (its
        ends rounded by its radius), named "put-down <shape>"."""
        T = finite_array("hand_pose", hand_pose, ndim=2)
        if T.shape != (4, 4):
            raise ValueError(f"hand_pose must be a (4, 4) pose world ← hand, got shape {T.shape}")
        T = T @ self.placement()
        R, p, name = T[:3, :3], T[:3, 3], f"put-down {self.shape}"
        if self.shape == "box":
            return Box(p, self.size, name=name, rotation=R)
        if self.shape == "sphere":
            return Sphere(p, float(self.size[0]), name=name)
        half = R[:, 2] * float(self.size[1]) / 2
        return Capsule(p - half, p + half, float(self.size[0]), name=name)

    def held_at(self, step):
        """Whether the hand holds it at skill step ``step`` (its window; always without one): a bool
        for one step, a bool array for an array of them."""
        step = np.asarray(step)
        if self.window is None:
            return np.ones(step.shape, bool) if step.ndim else True
        return (self.window[0] <= step) & (step < self.window[1])

    def held_along(self, phase) -> np.ndarray:
        """(N,) bool: whether it is held at each posture of a motion aimed at the phases ``phase`` (N,)
        (skill steps, fractional): each phase rounded to its step, as the compiled rollout and the
        Python step read it (:attr:`pbdqp.qp.state.StepState.skill_step`)."""
        return np.asarray(self.held_at(np.rint(np.asarray(phase, float))), bool).reshape(-1)

    def during(self, window) -> "HeldObject":
        """This object held during ``window`` (first, stop) skill steps (a new HeldObject)."""
        return HeldObject(self.shape, self.size, self.hand, self.offset, window, self.rests)

    @classmethod
    def from_scene(cls, scene: dict, hand: str | None = None) -> "HeldObject | None":
        """The held object a scene's ``[object]`` describes with ``shape`` and ``size`` (and
        ``offset``, ``rests``), held by ``hand`` (default: the scene's first active hand, else its robot's
        first hand); None when the object has no shape (the default: only the arm is modelled)."""
        entry = scene.get("object", {}) or {}
        if "shape" not in entry:
            return None
        if "size" not in entry:
            raise ValueError(f"scene {scene.get('name')!r}: [object] has a shape ({entry['shape']!r}) but no size")
        hands = scene.get("active_hands") or scene.get("robot", {}).get("hands") or []
        hand = hand if hand is not None else (hands[0] if hands else None)
        if hand is None:
            raise ValueError(f"scene {scene.get('name')!r}: which hand holds the object? name it in active_hands")
        return cls(entry["shape"], entry["size"], hand, entry.get("offset", (0.0, 0.0, 0.0)), rests=entry.get("rests", False))

    def __repr__(self):
        return (f"HeldObject({self.shape!r}, size={self.size.tolist()}, hand={self.hand!r}, offset={self.offset.tolist()}, "
                f"window={self.window}, rests={self.rests})")


def grasp_window(commands, hand: int) -> tuple[int, int] | None:
    """(first, stop) skill steps at which hand ``hand`` holds the object: from the first step its
    gripper command closes (h = 1) to the first step it opens again after it (the skill's last step
    + 1 when it never opens); None when it never closes. ``commands`` (T, n_hands) in {0, 1}
    (:meth:`pbdqp.Skill.hand_commands`)."""
    h = np.asarray(commands)[:, hand] > 0.5
    if not h.any():
        return None
    first = int(np.argmax(h))
    opened = np.flatnonzero(~h[first:])
    return first, int(first + opened[0]) if len(opened) else len(h)

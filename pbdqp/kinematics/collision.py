"""The robot's collision model: the URDF's ``<collision>`` elements, read once through pinocchio's
geometry model (coal shapes), each body on its joint of the :class:`KinematicTree`, with the balls
fitted to it (:func:`pbdqp.geometry.spheres.fit`: they contain the body) for the compiled controller.

Distances: coal gives the exact ones (a body's shape, or its balls, against an obstacle or another
body) with their witness points; a witness point w on the body of tree joint k moves with
J_w = J_lin,k − [w − p_k]ₓ J_ang,k (pinocchio's LOCAL_WORLD_ALIGNED joint Jacobian moved to w), so
a distance d between witness points w_a and w_b with unit n pointing from b to a changes by
∂d/∂θ = nᵀ (J_a − J_b).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from ..geometry import spheres
from .packages import search_dirs


@dataclass(eq=False)
class Body:
    """One collision body: a URDF ``<collision>`` element.

    Attributes
    ----------
    name : str, the geometry's name (pinocchio's: link name and index)
    link : str, the URDF link it belongs to
    joint : int, its joint in the tree (−1: fixed to the world)
    placement : (4, 4) its shape's pose in the joint's frame
    shape : coal geometry (metres)
    centres : (k, 3) the fitted balls' centres in the joint's frame, metres; radii : (k,) metres
    columns : frozenset of int, the entries of θ that move it (empty: it never moves)
    """

    name: str
    link: str
    joint: int
    placement: np.ndarray
    shape: object
    centres: np.ndarray
    radii: np.ndarray
    columns: frozenset


class CollisionModel:
    """The collision bodies of a robot (module docstring). Build with :meth:`from_robot`
    (:attr:`pbdqp.Robot.collision` keeps one per robot).

    Attributes
    ----------
    bodies : list of Body
    ball_joint : (B,) int, ball_centre : (B, 3), ball_radius : (B,): every body's balls, body after body
    body_start : (n_bodies + 1,) int, body i's balls are ``body_start[i]:body_start[i + 1]``
    body_joint : (n_bodies,) int, body_centre : (n_bodies, 3), body_radius : (n_bodies,): a ball
        about all of a body's balls (in its joint's frame)
    """

    def __init__(self, robot, bodies: list[Body]):
        self.robot = robot
        self.bodies = bodies
        self.names = [b.name for b in bodies]
        counts = [len(b.radii) for b in bodies]
        self.body_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.ball_joint = np.repeat([b.joint for b in bodies], counts).astype(np.int64)
        self.ball_centre = np.ascontiguousarray(np.vstack([b.centres for b in bodies]) if bodies else np.zeros((0, 3)))
        self.ball_radius = np.concatenate([b.radii for b in bodies]) if bodies else np.zeros(0)
        # one ball about each body's balls (its box's centre): far pairs are skipped with it
        self.body_joint = np.array([b.joint for b in bodies], dtype=np.int64)
        self.body_centre = np.array([(b.centres.min(axis=0) + b.centres.max(axis=0)) / 2 for b in bodies]).reshape(-1, 3)
        self.body_radius = np.array([float((np.linalg.norm(b.centres - c, axis=1) + b.radii).max())
                                     for b, c in zip(bodies, self.body_centre)])

    @classmethod
    def from_robot(cls, robot) -> "CollisionModel":
        """Read the robot's URDF ``<collision>`` elements (``pinocchio.buildGeomFromUrdf``, meshes
        found like the URDF's own ``package://`` URIs) and fit balls to each.

        Raises
        ------
        ValueError
            The URDF has no ``<collision>`` element, or a mesh cannot be read (the message names it).
        """
        model = robot.model
        dirs = [str(d) for d in search_dirs(robot.package_dirs)] + [str(robot.urdf_path.parent)]
        try:
            geometry = pin.buildGeomFromUrdf(model, str(robot.urdf_path), pin.COLLISION, package_dirs=dirs)
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"cannot read the collision geometry of {robot.urdf_path.name}: {exc}") from None
        if geometry.ngeoms == 0:
            raise ValueError(f"{robot.urdf_path.name} has no <collision> geometry: obstacles and self-collision "
                             "need the URDF's collision elements")
        columns_of = [frozenset()]  # per pinocchio joint id: the θ entries on its chain
        tree = robot.tree
        for k in range(tree.parent.shape[0]):
            parent = columns_of[tree.parent[k] + 1]
            columns_of.append(parent | ({int(tree.column[k])} if tree.column[k] >= 0 else set()))
        bodies = []
        for g in geometry.geometryObjects:
            placement = np.array(g.placement.homogeneous)
            try:
                centres, radii = spheres.fit(g.geometry, placement)
            except ValueError as exc:
                raise ValueError(f"{robot.urdf_path.name}, collision geometry {g.name!r}: {exc}") from None
            bodies.append(Body(g.name, model.frames[g.parentFrame].name, int(g.parentJoint) - 1, placement, g.geometry,
                               centres, radii, columns_of[int(g.parentJoint)]))
        return cls(robot, bodies)

    def with_held(self, held) -> "CollisionModel":
        """This model with a held object (:class:`pbdqp.geometry.held.HeldObject`) as one more body,
        the last, on its hand's joint: its solid at its placement in the hand's frame and the balls
        fitted to it."""
        tree = self.robot.tree
        h = self.robot.hand_names.index(held.hand) if held.hand in self.robot.hand_names else -1
        if h < 0:
            raise ValueError(f"the held object's hand {held.hand!r} is not one of the robot's hands {self.robot.hand_names}")
        joint = int(tree.hand_joint[h])
        hand = np.eye(4)
        hand[:3, :3] = tree.hand_rotation[h] if tree.hand_rotation is not None else np.eye(3)
        hand[:3, 3] = tree.hand_offset[h]
        placement = hand @ held.placement()  # joint ← hand ← object
        shape = held.coal()
        centres, radii = spheres.fit(shape, placement)
        columns, k = set(), joint
        while k >= 0:  # the θ entries that move the hand's joint
            if tree.column[k] >= 0:
                columns.add(int(tree.column[k]))
            k = int(tree.parent[k])
        body = Body(held.name, held.hand, joint, placement, shape, centres, radii, frozenset(columns))
        return CollisionModel(self.robot, self.bodies + [body])

    # ------------------------------------------------------------------ pairs
    def index(self, name: str) -> list[int]:
        """The bodies of a link (by link name) or the body of a geometry name."""
        found = [i for i, b in enumerate(self.bodies) if name in (b.link, b.name)]
        if not found:
            raise ValueError(f"no collision body or link {name!r}; the robot's are {sorted({b.link for b in self.bodies})}")
        return found

    def adjacent(self, a: int, b: int) -> bool:
        """Whether bodies a and b sit on one joint or on a joint and its parent (they always touch)."""
        ja, jb = self.bodies[a].joint, self.bodies[b].joint
        parent = self.robot.tree.parent
        return ja == jb or (jb >= 0 and parent[jb] == ja) or (ja >= 0 and parent[ja] == jb)

    def moving_pairs(self) -> list[tuple[int, int]]:
        """The body pairs that move relative to each other (some joint of θ lies between them) and
        are not adjacent."""
        out = []
        for a in range(len(self.bodies)):
            for b in range(a + 1, len(self.bodies)):
                if self.bodies[a].columns != self.bodies[b].columns and not self.adjacent(a, b):
                    out.append((a, b))
        return out

    def srdf_pairs(self, path) -> set[tuple[int, int]]:
        """The body pairs an SRDF file's ``<disable_collisions link1= link2=>`` elements name."""
        try:
            root = ET.parse(Path(path)).getroot()
        except (ET.ParseError, OSError) as exc:
            raise ValueError(f"cannot read SRDF {path}: {exc}") from None
        out = set()
        links = {b.link for b in self.bodies}
        for e in root.iter("disable_collisions"):
            l1, l2 = e.get("link1"), e.get("link2")
            if l1 in links and l2 in links:
                out |= {tuple(sorted((a, b))) for a in self.index(l1) for b in self.index(l2)}
        return out

    # ------------------------------------------------------------------ geometry at a posture
    @staticmethod
    def placed(R, p, joint: int, M) -> np.ndarray:
        """(4, 4) world pose of a shape with pose M (4, 4) in joint ``joint``'s frame (−1: the world)."""
        if joint < 0:
            return M
        out = np.eye(4)
        out[:3, :3] = R[joint] @ M[:3, :3]
        out[:3, 3] = R[joint] @ M[:3, 3] + p[joint]
        return out

    def ball_centres(self, R, p) -> np.ndarray:
        """(B, 3) the balls' centres in the world, metres, from the joint frames R, p."""
        out = self.ball_centre.copy()
        moving = self.ball_joint >= 0
        k = self.ball_joint[moving]
        out[moving] = np.einsum("bij,bj->bi", R[k], self.ball_centre[moving]) + p[k]
        return out

    def point_jacobian(self, R, p, J, joint: int, w) -> np.ndarray:
        """(3, n_joints) ∂w/∂θ of a world point w (3,) carried by joint ``joint`` (zero for the world)."""
        if joint < 0:
            return np.zeros((3, self.robot.n_joints))
        r = np.asarray(w, float) - p[joint]
        Jl, Ja = J[joint, :3], J[joint, 3:]
        return Jl - np.array([r[1] * Ja[2] - r[2] * Ja[1], r[2] * Ja[0] - r[0] * Ja[2], r[0] * Ja[1] - r[1] * Ja[0]])

    def shapes(self, R, p, body: int, centres=None):
        """[(coal geometry, coal.Transform3s)] of a body in the world: its balls when given every
        ball's world centre (B, 3) (:meth:`ball_centres`), else its exact shape."""
        b = self.bodies[body]
        if centres is not None:
            return [(coal.Sphere(float(r)), coal.Transform3s(np.eye(3), c))
                    for c, r in zip(centres[self.body_start[body]:self.body_start[body + 1]], b.radii)]
        M = self.placed(R, p, b.joint, b.placement)
        return [(b.shape, coal.Transform3s(M[:3, :3], M[:3, 3]))]


def distance(first, second):
    """The coal distance between two placed shapes, each (geometry, Transform3s): (d, w1 (3,),
    w2 (3,), n (3,)) with d in metres (negative: penetration depth), w1, w2 the witness points and
    n the unit vector from the second towards the first (d grows as the first moves along n)."""
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    d = coal.distance(first[0], first[1], second[0], second[1], request, result)
    w1, w2, n = np.array(result.getNearestPoint1()), np.array(result.getNearestPoint2()), -np.array(result.normal)
    if not np.linalg.norm(n) > 0.5:  # no normal reported: along the witness points
        n = (w1 - w2) / max(np.linalg.norm(w1 - w2), 1e-300)
    return d, w1, w2, n

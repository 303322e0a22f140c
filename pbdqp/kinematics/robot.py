"""Robot kinematics: a thin, fast wrapper over pinocchio (paper IV-C, the Jacobian of eq. 6).

The wrapper fixes the joint order of the decision vector θ (the order the URDF lists its movable
joints, or the order given by ``joints``), maps it to pinocchio's own ordering, and returns the
translational positions and world-frame Jacobians of the hand frames stacked hand after hand:
``hands(θ) = (x_r, y_r, z_r, x_l, y_l, z_l)`` for HOAP-2. Hands held in orientation as well
(``orientation=``) add three coordinates each after all the positions, L Log(R_refᵀR), with their
Jacobian rows L J_l(φ)⁻¹ R_refᵀ Jw (:func:`pbdqp.kinematics.so3.coordinates`).

Single configurations go through pinocchio. Batches go through the numpy evaluator of the robot's
:class:`~pbdqp.kinematics.tree.KinematicTree` (``robot.tree``, read once from the pinocchio model),
which is what makes cost maps over thousands of contexts cheap; the compiled and casadi evaluators
are built from the same tree.
"""

from __future__ import annotations

import hashlib
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..util.checks import finite_array
from . import batch
from .packages import resolve
from .tree import KinematicTree
from ..util.resources import robot_path
from . import compiled, so3

#: Default L (metres per radian) of the orientation coordinates x_φ = L Log(R_refᵀ R): a hand's
#: size, so that 1° (17 mrad) weighs like 1.7 mm and 5° like 8.7 mm beside the 1 cm of a grasp.
ORIENTATION_LENGTH = 0.1


def _urdf_movable_joints(path: Path) -> list[str]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"cannot read URDF {path}: {exc}") from None
    if root.tag != "robot":
        raise ValueError(f"cannot read URDF {path}: root element is <{root.tag}>, expected <robot>")
    return [j.get("name") for j in root.iter("joint") if j.get("type") in ("revolute", "prismatic")]


#: A hand's point farther than this many times its chain's reach from the chain's base is refused as
#: a unit mistake (:meth:`Robot.unit_mistake`): metres, where millimetres were probably typed.
FAR_FACTOR = 10.0

#: Degrees: how far apart two records' reference orientations may be and still be one robot's. Log
#: near a half turn reads the angle through arccos, whose round-off there is ~1e-8 rad (6e-7°): a
#: record of a hand that points down at rest (Panda, iCub) came back 1.2e-6° from itself.
REFERENCE_TOLERANCE = 1e-4


class Robot:
    """Kinematics of a fixed-base robot with hand frames held in position (and, for those named in
    ``orientation``, in orientation too).

    Use :meth:`from_urdf` or :meth:`hoap2` to build one.

    Attributes
    ----------
    urdf_path : pathlib.Path
    joint_names : list of str, length ``n_joints`` (the order of θ)
    hand_names : list of str, length ``n_hands``
    lower, upper : (n_joints,) joint limits in radians (metres for prismatic joints)
    max_velocity : (n_joints,) the URDF's ``<limit velocity>`` of each joint, rad/s (m/s for
        prismatic joints), as pinocchio reads it
    neutral : (n_joints,) zero configuration (HOAP-2: both arms straight forward)
    rest : (n_joints,) the posture demonstrations start from by default: given to :meth:`from_urdf`
        (or a scene's ``[robot] rest``), else the zero posture clipped into the limits
    package_dirs : list of Path, the folders ``package://`` URIs of this robot resolve against
    orientation : list of str, the hands held in orientation too (in the order of the hands)
    orientation_length : float, metres per radian of their orientation coordinates
    n_x : int, the length of the hand coordinates x (3 per hand, 3 more per hand held in orientation)
    """

    def __init__(self, model: pin.Model, urdf_path: Path, joints: list[str], hands: list[str], rest=None,
                 package_dirs=(), orientation=(), orientation_length: float = ORIENTATION_LENGTH):
        self.model = model
        self.data = model.createData()
        self.urdf_path = Path(urdf_path)
        self.joint_names = list(joints)
        self.hand_names = list(hands)
        self.n_joints = len(joints)
        self.n_hands = len(hands)
        self._q_index = np.array([model.joints[model.getJointId(j)].idx_q for j in joints], dtype=int)
        self._q_full = pin.neutral(model)
        self._q_buffer = self._q_full.copy()
        self._frame_ids = [model.getFrameId(h) for h in hands]
        fixed = [h for h, f in zip(hands, self._frame_ids) if model.frames[f].parentJoint == 0]
        if fixed:  # the hands' evaluators hang every hand on a joint
            raise ValueError(f"hand frames {fixed} are fixed to the world: no joint moves them; name frames on the arms")
        self.lower = model.lowerPositionLimit[self._q_index].copy()
        self.upper = model.upperPositionLimit[self._q_index].copy()
        self.max_velocity = model.velocityLimit[[model.joints[model.getJointId(j)].idx_v for j in joints]].copy()
        self.neutral = np.zeros(self.n_joints)
        self.package_dirs = [Path(d) for d in package_dirs]
        if rest is None:
            self.rest = np.clip(self.neutral, self.lower, self.upper)
        else:
            rest = finite_array("rest", rest, ndim=1)
            if rest.shape != (self.n_joints,):
                raise ValueError(f"rest must have {self.n_joints} values (one per joint of θ: {', '.join(joints)}), got {rest.shape}")
            outside = [j for j, v, lo, hi in zip(joints, rest, self.lower, self.upper) if not lo - 1e-12 <= v <= hi + 1e-12]
            if outside:
                raise ValueError(f"rest puts joints {outside} outside their limits")
            self.rest = rest
        self._identity = self._reach = None
        orientation = [orientation] if isinstance(orientation, str) else list(orientation or ())
        unknown = [h for h in orientation if h not in self.hand_names]
        if unknown or len(set(orientation)) != len(orientation):
            raise ValueError(f"orientation must name hands of {self.hand_names}, each once; got {orientation}")
        try:
            length = float(orientation_length)
        except (TypeError, ValueError):
            length = float("nan")
        if not np.isfinite(length) or length <= 0:
            raise ValueError(f"orientation_length must be a positive number of metres per radian, got {orientation_length!r}")
        self.orientation = [h for h in self.hand_names if h in orientation]  # in the order of the hands
        self.orientation_length = length
        held = [self.hand_names.index(h) for h in self.orientation]
        oMf = self._update(self.rest, jacobian=False)[1].oMf
        reference = np.array([oMf[self._frame_ids[h]].rotation for h in held]).reshape(-1, 3, 3)
        self.tree = KinematicTree.from_pinocchio(model, self._q_index, self._frame_ids, self._q_full, held, reference, length)
        self.n_x = self.tree.n_x

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(cls, path, joints=None, hands=("r_hand", "l_hand"), rest=None, package_dirs=None, orientation=(),
                  orientation_length: float = None) -> "Robot":
        """Load a fixed-base robot from a URDF file.

        Parameters
        ----------
        path : str or Path
            The URDF file, or a ``package://pkg/path`` URI (see :mod:`pbdqp.kinematics.packages`).
        joints : sequence of str, optional
            The joints that make up θ, in order. Default: every revolute or prismatic joint in the
            order the URDF lists them. Joints left out are held at zero.
        hands : sequence of str
            Frames (links) whose positions are the hand positions x.
        rest : (n_joints,) optional, radians (metres for prismatic joints)
            The posture demonstrations start from by default (default: zero, clipped into the limits).
        package_dirs : sequence of str or Path, optional
            Folders that hold package folders, searched first for ``package://`` URIs (the URDF's
            own and its meshes'), before ROS_PACKAGE_PATH and an installed example-robot-data.
        orientation : sequence of str, optional
            Hands (of ``hands``) held in orientation as well as in position. Their x gains three
            coordinates, x_φ = L Log(R_refᵀ R) (:func:`pbdqp.kinematics.so3.coordinates`), after
            all the positions; the reference R_ref is the hand's orientation at ``rest``. Default:
            none (the paper: positions only).
        orientation_length : float, metres per radian (default :data:`ORIENTATION_LENGTH`)
            L of the orientation coordinates: a turn of 1 rad counts like a displacement of L.

        Raises
        ------
        FileNotFoundError
            The file does not exist (or a ``package://`` URI resolves nowhere).
        ValueError
            The file is not a readable URDF, a joint is not a one-degree-of-freedom joint of the
            model, a hand frame is unknown, or ``rest`` has the wrong size or leaves the limits.
        """
        package_dirs = [Path(d) for d in (package_dirs or ())]
        path = resolve(path, package_dirs)
        if not path.is_file():
            raise FileNotFoundError(f"URDF file not found: {path}")
        movable = _urdf_movable_joints(path)
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"cannot read URDF {path}: {exc}") from None
        joints = list(movable if joints is None else joints)
        if not joints:
            raise ValueError(f"URDF {path} has no revolute or prismatic joint")
        for j in joints:
            if not model.existJointName(j):
                raise ValueError(f"unknown joint {j!r}; the URDF has {list(model.names)[1:]}")
            if model.joints[model.getJointId(j)].nq != 1:
                raise ValueError(f"joint {j!r} has {model.joints[model.getJointId(j)].nq} coordinates; only 1-DoF joints are supported")
        if len(set(joints)) != len(joints):
            raise ValueError(f"joints listed more than once: {joints}")
        hands = [hands] if isinstance(hands, str) else list(hands)
        if not hands:
            raise ValueError("at least one hand frame is needed")
        frames = [f.name for f in model.frames]
        for h in hands:
            if h not in frames:
                raise ValueError(f"unknown hand frame {h!r}; the URDF has frames {frames[1:]}")
        return cls(model, path, joints, hands, rest=rest, package_dirs=package_dirs, orientation=orientation,
                   orientation_length=ORIENTATION_LENGTH if orientation_length is None else orientation_length)

    @classmethod
    def hoap2(cls) -> "Robot":
        """The HOAP-2 upper body of ``robots/hoap2.urdf``: θ = (torso, right arm ×4, left arm ×4),
        resting with the arms hanging (shoulder pitch π/2), a small roll outwards and the elbows bent."""
        rest = [0.0, np.pi / 2, -0.15, 0.0, -0.3, np.pi / 2, 0.15, 0.0, -0.3]
        return cls.from_urdf(robot_path("hoap2.urdf"), rest=rest)

    # ------------------------------------------------------------------ identity
    def identity(self) -> dict:
        """What a DemoSet or Skill records of its robot: the URDF's name and content hash (sha256),
        the joints of θ and the hand frames, in order (JSON-ready; read from the file once)."""
        if self._identity is None:
            data = self.urdf_path.read_bytes()
            try:
                name = ET.fromstring(data).get("name", "")
            except ET.ParseError:
                name = ""
            self._identity = {"name": name, "urdf_sha256": hashlib.sha256(data).hexdigest(),
                              "joints": list(self.joint_names), "hands": list(self.hand_names)}
            if self.orientation:  # absent for position-only robots: their records are the paper's
                self._identity["orientation"] = {
                    "hands": list(self.orientation), "length": self.orientation_length,
                    "reference": [so3.log(R).tolist() for R in self.tree.orientation_reference]}
        return {key: (dict(v) if isinstance(v, dict) else list(v) if isinstance(v, list) else v)
                for key, v in self._identity.items()}

    def differences(self, record) -> list[str]:
        """How this robot differs from a recorded :meth:`identity` (empty when it is the same)."""
        self.identity()
        mine, out = self._identity, []
        for key, what in (("joints", "joints"), ("hands", "hand frames")):
            if list(record.get(key, mine[key])) != mine[key]:
                out.append(f"{what} {list(record[key])} (recorded) vs {mine[key]} (this robot)")
        theirs, ours = record.get("orientation"), mine.get("orientation")
        if (theirs or {}).get("hands", []) != (ours or {}).get("hands", []):
            out.append(f"hands held in orientation {(theirs or {}).get('hands', [])} (recorded) vs "
                       f"{(ours or {}).get('hands', [])} (this robot)")
        elif theirs and ours:
            if abs(float(theirs["length"]) - ours["length"]) > 1e-12:
                out.append(f"orientation length {theirs['length']} m/rad (recorded) vs {ours['length']} (this robot)")
            turn = np.degrees(so3.angle(so3.exp(np.array(theirs["reference"], float)), self.tree.orientation_reference)).max()
            if turn > REFERENCE_TOLERANCE:
                out.append(f"reference orientations (the hands at rest) {turn:.3g}° apart: the rest postures differ")
        if record.get("urdf_sha256", mine["urdf_sha256"]) != mine["urdf_sha256"]:
            out.append(f"URDF {record.get('name') or '?'} sha256 {record['urdf_sha256'][:12]}… (recorded) vs "
                       f"{mine['name'] or '?'} {mine['urdf_sha256'][:12]}… ({self.urdf_path.name})")
        return out

    # ------------------------------------------------------------------ kinematics
    def _check_theta(self, theta) -> np.ndarray:
        theta = finite_array("theta", theta, ndim=(1, 2))
        if theta.shape[-1] != self.n_joints:
            raise ValueError(f"theta must have {self.n_joints} joint values ({', '.join(self.joint_names)}) per configuration, "
                             f"got shape {theta.shape}")
        return theta

    def _update(self, theta: np.ndarray, jacobian: bool):
        """pinocchio's frames (and joint Jacobians) at one θ; returns (model, data)."""
        model, data, q = self.model, self.data, self._q_buffer
        q[self._q_index] = theta
        if jacobian:
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
        else:
            pin.framesForwardKinematics(model, data, q)
        return model, data

    def _frames(self, theta: np.ndarray, jacobian: bool):
        """pinocchio's hand frames at one θ: their placements (``data.oMf``), positions (3 n_hands,)
        and, if asked, 6-row LOCAL_WORLD_ALIGNED Jacobians (a list of (6, n_joints), else None)."""
        model, data = self._update(theta, jacobian)
        x = np.concatenate([data.oMf[f].translation for f in self._frame_ids])
        J6 = [pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:, self._q_index] for f in self._frame_ids] if jacobian else None
        return data.oMf, x, J6

    def _single(self, theta: np.ndarray, jacobian: bool):
        oMf, x, J6 = self._frames(theta, jacobian)
        held = self.tree.orientation_hands
        J = np.concatenate([j[:3] for j in J6]) if jacobian else None
        if len(held):
            R = np.array([oMf[self._frame_ids[h]].rotation for h in held])
            Jw = np.array([J6[h][3:] for h in held]) if jacobian else np.zeros((len(held), 3, 0))
            if compiled.available():  # the compiled twin of so3.coordinates (tested equal): 1 µs, not 50
                x_phi, J_phi = np.empty(3 * len(held)), np.empty((3 * len(held), Jw.shape[2]))
                compiled.coordinates(R, Jw, self.tree.orientation_reference, self.orientation_length, x_phi, J_phi)
            else:
                x_phi, J_phi = so3.coordinates(R, self.tree.orientation_reference, self.orientation_length, Jw if jacobian else None)
            x = np.concatenate([x, x_phi])
            J = np.concatenate([J, J_phi]) if jacobian else None
        return x, J

    def hands(self, theta) -> np.ndarray:
        """The hand coordinates x by forward kinematics: the hand positions, then the orientation
        coordinates of the hands held in orientation (none unless ``orientation`` was given).

        Parameters
        ----------
        theta : (n_joints,) or (N, n_joints) array, radians

        Returns
        -------
        (n_x,) or (N, n_x) array, metres, world frame, hands stacked in order (n_x = 3 n_hands
        without orientation).
        """
        theta = self._check_theta(theta)
        if theta.ndim == 2:
            return batch.forward(self.tree, theta)[0]
        return self._single(theta, jacobian=False)[0]

    def jacobian(self, theta) -> np.ndarray:
        """The Jacobian ∂x/∂θ of the hand coordinates: translational rows (world frame), then the
        orientation rows L J_l(φ)⁻¹ R_refᵀ Jw of the hands held in orientation.

        Parameters
        ----------
        theta : (n_joints,) or (N, n_joints) array, radians

        Returns
        -------
        (n_x, n_joints) or (N, n_x, n_joints) array, metres per radian.
        """
        return self.hands_and_jacobian(theta)[1]

    def hands_and_jacobian(self, theta):
        """Both :meth:`hands` and :meth:`jacobian` from one forward-kinematics pass."""
        theta = self._check_theta(theta)
        if theta.ndim == 2:
            return batch.forward(self.tree, theta, jacobian=True)
        return self._single(theta, jacobian=True)

    def hand_poses(self, theta, jacobian: bool = False):
        """The hand frames' positions and orientations, and if asked their linear and angular
        Jacobians (LOCAL_WORLD_ALIGNED: world axes at the frame's origin).

        Parameters
        ----------
        theta : (n_joints,) or (N, n_joints) array, radians

        Returns
        -------
        x : (..., 3 n_hands) metres; R : (..., n_hands, 3, 3) rotations world ← hand;
        J : (..., 3 n_hands, n_joints) metres per radian, ẋ = J θ̇, or None;
        Jw : (..., 3 n_hands, n_joints), the angular velocity ω = Jw θ̇ in world axes, or None.
        One θ goes through pinocchio, a batch through the tree's numpy evaluator (tested equal).
        """
        theta = self._check_theta(theta)
        nh3 = 3 * self.n_hands
        if theta.ndim == 2:
            x, J, R, Jw = batch.forward(self.tree, theta, jacobian=jacobian, orientation=True)
            return x[:, :nh3], R, None if J is None else J[:, :nh3], Jw
        oMf, x, J6 = self._frames(theta, jacobian)
        R = np.array([oMf[f].rotation for f in self._frame_ids])
        if not jacobian:
            return x, R, None, None
        return x, R, np.concatenate([j[:3] for j in J6]), np.concatenate([j[3:] for j in J6])

    def orientation_coordinates(self, R) -> np.ndarray:
        """x_φ (..., 3 m) of the rotations R (..., m, 3, 3) (world ← hand) of the hands held in
        orientation, in the order of :attr:`orientation` (:func:`pbdqp.kinematics.so3.coordinates`)."""
        return so3.coordinates(np.asarray(R, float), self.tree.orientation_reference, self.orientation_length)[0]

    def orientations(self, x) -> np.ndarray:
        """The rotations (..., m, 3, 3) of the hands held in orientation from hand coordinates x
        (..., n_x) (the inverse of :meth:`orientation_coordinates`)."""
        x = np.asarray(x, float)
        return so3.rotations(x[..., 3 * self.n_hands:], self.tree.orientation_reference, self.orientation_length)

    def hands_and_jacobian_unchecked(self, theta: np.ndarray):
        """:meth:`hands_and_jacobian` for one finite (n_joints,) float array, without validation (hot loops)."""
        return self._single(theta, jacobian=True)

    def joint_frames(self, theta, jacobian: bool = False):
        """Every joint frame of the model at one θ, through pinocchio: the tree's joints in the order
        of :attr:`tree` (pinocchio's joint ids 1, 2, …).

        Parameters
        ----------
        theta : (n_joints,) radians

        Returns
        -------
        R : (n_tree, 3, 3) rotations world ← joint; p : (n_tree, 3) origins, metres;
        J : (n_tree, 6, n_joints) their LOCAL_WORLD_ALIGNED Jacobians (the origin's velocity, then
        the angular velocity, world axes) per unit θ̇, or None unless ``jacobian``.
        """
        theta = self._check_theta(theta)
        if theta.ndim != 1:
            raise ValueError(f"joint_frames takes one θ of shape ({self.n_joints},), got {theta.shape}")
        model, data = self._update(theta, jacobian)  # both ways update data.oMi
        R = np.array([data.oMi[k].rotation for k in range(1, model.njoints)]).reshape(-1, 3, 3)
        p = np.array([data.oMi[k].translation for k in range(1, model.njoints)]).reshape(-1, 3)
        J = None
        if jacobian:
            J = np.array([pin.getJointJacobian(model, data, k, pin.LOCAL_WORLD_ALIGNED)[:, self._q_index]
                          for k in range(1, model.njoints)]).reshape(-1, 6, self.n_joints)
        return R, p, J

    def frame_id(self, frame: str) -> int:
        """pinocchio's id of the URDF frame ``frame`` (a link or a joint's frame), refused with the
        names of a few frames the robot has when it has none of that name."""
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            names = [f.name for f in self.model.frames if f.name != "universe"]
            raise ValueError(f"the robot {self.urdf_path.name} has no frame {frame!r}; its frames include "
                             f"{', '.join(map(repr, names[-8:]))} ({len(names)} in all)")
        return self.model.getFrameId(frame)

    def frame_tree(self, frame_ids) -> KinematicTree:
        """The :class:`KinematicTree` of this robot's joints with the frames ``frame_ids`` (:meth:`frame_id`)
        as its "hands", for the compiled frame kinematics (:mod:`pbdqp.kinematics.frames`); made once
        per tuple of frames and kept with the robot."""
        kept = self.__dict__.setdefault("_frame_trees", {})
        key = tuple(int(f) for f in frame_ids)
        if key not in kept:
            kept[key] = KinematicTree.from_pinocchio(self.model, self._q_index, list(key), self._q_full)
        return kept[key]

    def frame_kinematics(self, theta: np.ndarray, frame_ids, jacobian: bool = True):
        """The placements of frames ``frame_ids`` (:meth:`frame_id`) at one finite θ (n_joints,)
        through one pinocchio pass, and their Jacobians in the frame's own axes (pinocchio's LOCAL:
        the body twist (v, ω) per unit θ̇), as pink reads them.

        Returns
        -------
        placements : list of pinocchio.SE3 (world ← frame; copies), metres
        jacobians : list of (6, n_joints) arrays (linear rows first), or None unless ``jacobian``
        """
        model, data = self._update(theta, jacobian)
        placements = [data.oMf[f].copy() for f in frame_ids]
        if not jacobian:
            return placements, None
        return placements, [pin.getFrameJacobian(model, data, f, pin.LOCAL)[:, self._q_index] for f in frame_ids]

    @property
    def collision(self):
        """The robot's collision model (:class:`pbdqp.kinematics.collision.CollisionModel`): the
        URDF's ``<collision>`` geometry and the balls fitted to it, read once."""
        if "_collision" not in self.__dict__:
            from .collision import CollisionModel
            self.__dict__["_collision"] = CollisionModel.from_robot(self)
        return self.__dict__["_collision"]

    def reach(self) -> tuple[np.ndarray, np.ndarray]:
        """(base (n_hands, 3), reach (n_hands,)) in metres: no posture within the joint limits puts
        hand h farther than reach[h] from base[h] (:meth:`KinematicTree.reach`)."""
        if self._reach is None:
            self._reach = self.tree.reach(self.lower, self.upper)
        return self._reach[0].copy(), self._reach[1].copy()

    def reach_distances(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(distance (n_hands,), reach (n_hands,)) metres: each hand's point in ``points`` (3 n_hands,)
        from the base of its chain, and that chain's reach (:meth:`reach`)."""
        distance, _ = self._reach_lists(points)  # (makes the reach when not made yet)
        return np.array(distance), self._reach[1]

    def _reach_lists(self, points) -> tuple[list, list]:
        """:meth:`reach_distances` as lists of Python floats (a few points: no numpy call per point)."""
        if self._reach is None:
            self.reach()
        kept = self.__dict__.get("_reach_floats")
        if kept is None or kept[0] is not self._reach:  # made from this very reach
            kept = self.__dict__["_reach_floats"] = (self._reach, self._reach[0].tolist(), self._reach[1].tolist())
        _, base, reach = kept
        points = np.asarray(points, float).reshape(-1, 3).tolist()
        if len(points) != len(base):
            raise ValueError(f"reach_distances takes one point per hand ({3 * len(base)} coordinates), got {3 * len(points)}")
        return list(map(math.dist, points, base)), reach

    def unreachable(self, points) -> list[str]:
        """Plain sentences for the hands whose point in ``points`` (3 n_hands,) lies beyond their reach."""
        distance, reach = self._reach_lists(points)
        return [f"the point for hand {name!r} is {distance[h]:.3f} m from the base of its chain, "
                f"beyond its reach of {reach[h]:.3f} m"
                for h, name in enumerate(self.hand_names) if distance[h] > reach[h]]

    def unit_mistake(self, points) -> str | None:
        """A sentence when a hand's point in ``points`` (3 n_hands,) lies more than :data:`FAR_FACTOR`
        times its chain's reach from the chain's base — no task puts an object there, and such a number
        is usually millimetres typed for metres — else None."""
        distance, reach = self._reach_lists(points)
        for h, name in enumerate(self.hand_names):
            if distance[h] > FAR_FACTOR * reach[h]:
                coords = ", ".join(f"{v:g}" for v in np.asarray(points, float).reshape(-1, 3)[h])
                return (f"the point ({coords}) for hand {name!r} is {distance[h]:.1f} m from the base of its chain, "
                        f"{distance[h] / reach[h]:.0f}× its reach of {reach[h]:.3f} m: positions are in metres (millimetres typed?)")
        return None

    def configuration(self, theta) -> np.ndarray:
        """pinocchio's configuration vector q (model.nq,) for θ (n_joints,): the joints outside θ
        at their neutral values."""
        theta = self._check_theta(theta)
        if theta.ndim != 1:
            raise ValueError(f"configuration takes one θ of shape ({self.n_joints},), got {theta.shape}")
        q = self._q_full.copy()
        q[self._q_index] = theta
        return q

    def clip(self, theta) -> np.ndarray:
        """θ clipped to the joint limits (a new array)."""
        return np.clip(theta, self.lower, self.upper)

    def __repr__(self) -> str:
        held = f", orientation={self.orientation}" if self.orientation else ""
        return f"Robot({self.urdf_path.name!r}, joints={self.n_joints}, hands={self.hand_names}{held})"

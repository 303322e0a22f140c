"""The one description of a robot's kinematic tree, read once from a pinocchio model.

Every kinematics evaluator of pbdqp is built from a :class:`KinematicTree`: pinocchio itself for one
θ (:class:`pbdqp.Robot`), numpy for a batch (:func:`pbdqp.kinematics.batch.forward`), the compiled
kernel (:func:`pbdqp.kinematics.compiled.hand_kinematics`) and casadi
(:func:`pbdqp.kinematics.symbolic.casadi_kinematics`). Axes are taken exactly as the model gives
them (any sign, any direction); the tree is a set of plain arrays so that compiled code can read it.

Conventions: joint k's frame is ``R_k = R_parent · R_place[k] · Rot(axis[k], q_k)`` and
``p_k = p_parent + R_parent · t_place[k]`` (plus ``R_parent R_place[k] axis[k] q_k`` for a prismatic
joint); a hand frame sits at ``p_j + R_j · hand_offset`` of its parent joint j. Positions in metres,
angles in radians, world frame = the model's root frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .compiled import kernel_array


@dataclass(frozen=True, eq=False)
class KinematicTree:
    """Joint placements, axes and types of a fixed-base tree, and the hand frames on it.

    Attributes
    ----------
    parent : (n_tree,) int, index of the parent joint (−1 for a child of the root)
    R_place : (n_tree, 3, 3) placement rotation of each joint in its parent joint's frame
    t_place : (n_tree, 3) placement translation, metres
    axis : (n_tree, 3) unit axis in the joint's own frame, exactly as the model gives it
    revolute : (n_tree,) bool (False: prismatic)
    column : (n_tree,) int, the entry of θ that drives the joint, −1 for a joint held fixed
    fixed : (n_tree,) value of a joint held fixed (radians or metres)
    hand_joint : (n_hands,) int, the parent joint of each hand frame
    hand_offset : (n_hands, 3) hand frame position in its parent joint's frame, metres
    hand_rotation : (n_hands, 3, 3) hand frame orientation in its parent joint's frame
    ancestors : (n_hands, depth) int, the joints from the root to each hand's joint, padded with −1
    n_joints : int, the length of θ
    orientation_hands : (m,) int, the hands held in orientation too (indices into the hands)
    orientation_reference : (m, 3, 3) their reference orientations R_ref (world ← reference)
    orientation_length : float, metres per radian: x_φ = L Log(R_refᵀ R) (:func:`pbdqp.kinematics.so3.coordinates`)

    x, the hand coordinates every evaluator returns, is the hands' positions (3 n_hands) followed
    by the orientation coordinates of the hands held in orientation (3 m): ``n_x = 3 n_hands + 3 m``.
    """

    parent: np.ndarray
    R_place: np.ndarray
    t_place: np.ndarray
    axis: np.ndarray
    revolute: np.ndarray
    column: np.ndarray
    fixed: np.ndarray
    hand_joint: np.ndarray
    hand_offset: np.ndarray
    ancestors: np.ndarray
    n_joints: int
    hand_rotation: np.ndarray | None = None
    orientation_hands: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    orientation_reference: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    orientation_length: float = 0.1

    @classmethod
    def from_pinocchio(cls, model: pin.Model, q_index, frame_ids, q_default, orientation_hands=(),
                       orientation_reference=None, orientation_length: float = 0.1) -> "KinematicTree":
        """Read the tree of a pinocchio model.

        Parameters
        ----------
        model : pinocchio.Model, every joint with one coordinate
        q_index : (n_joints,) int, pinocchio ``idx_q`` of each entry of θ
        frame_ids : sequence of int, pinocchio frame ids of the hands
        q_default : (model.nq,) configuration of the joints that are not in θ
        orientation_hands, orientation_reference, orientation_length : the hands held in
            orientation, as in the class's attributes (default: none)
        """
        column_of = {int(q): c for c, q in enumerate(q_index)}
        rows = []
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            if jm.nq != 1:
                raise ValueError(f"joint {model.names[jid]!r} has {jm.nq} coordinates; only 1-DoF joints are supported")
            jd = jm.createData()
            jm.calc(jd, np.zeros(model.nq))
            S = np.array(jd.S).reshape(6)  # motion subspace: (linear, angular)
            revolute = bool(np.linalg.norm(S[3:]) > 0.5)
            axis = S[3:] if revolute else S[:3]
            placement = model.jointPlacements[jid]
            rows.append((int(model.parents[jid]) - 1, np.array(placement.rotation), np.array(placement.translation),
                         axis / np.linalg.norm(axis), revolute, column_of.get(jm.idx_q, -1), float(q_default[jm.idx_q])))
        hand_joint, hand_offset, hand_rotation, chains = [], [], [], []
        for fid in frame_ids:
            frame = model.frames[fid]
            j = int(frame.parentJoint) - 1
            chain = []
            k = j
            while k >= 0:
                chain.append(k)
                k = rows[k][0]
            hand_joint.append(j)
            hand_offset.append(np.array(frame.placement.translation))
            hand_rotation.append(np.array(frame.placement.rotation))
            chains.append(chain[::-1])
        depth = max([len(c) for c in chains] + [1])
        ancestors = np.full((len(chains), depth), -1, dtype=np.int64)
        for h, c in enumerate(chains):
            ancestors[h, : len(c)] = c
        nt = len(rows)
        return cls(
            parent=np.array([r[0] for r in rows], dtype=np.int64),
            R_place=np.array([r[1] for r in rows], dtype=np.float64).reshape(nt, 3, 3),
            t_place=np.array([r[2] for r in rows], dtype=np.float64).reshape(nt, 3),
            axis=np.array([r[3] for r in rows], dtype=np.float64).reshape(nt, 3),
            revolute=np.array([r[4] for r in rows], dtype=np.bool_),
            column=np.array([r[5] for r in rows], dtype=np.int64),
            fixed=np.array([r[6] for r in rows], dtype=np.float64),
            hand_joint=np.array(hand_joint, dtype=np.int64),
            hand_offset=np.array(hand_offset, dtype=np.float64).reshape(len(chains), 3),
            ancestors=ancestors,
            n_joints=len(q_index),
            hand_rotation=np.array(hand_rotation, dtype=np.float64).reshape(len(chains), 3, 3),
            orientation_hands=np.array(orientation_hands, dtype=np.int64).reshape(-1),
            orientation_reference=np.array(np.zeros((0, 3, 3)) if orientation_reference is None else orientation_reference,
                                           dtype=np.float64).reshape(-1, 3, 3),
            orientation_length=float(orientation_length),
        )

    @property
    def n_hands(self) -> int:
        """Number of hand frames."""
        return len(self.hand_joint)

    @property
    def n_x(self) -> int:
        """The length of the hand coordinates x: 3 per hand and 3 per hand held in orientation."""
        return 3 * self.n_hands + 3 * len(self.orientation_hands)

    def arrays(self) -> tuple:
        """The tree as the tuple of the 15 contiguous arrays the compiled evaluator takes (order of the
        fields, the orientation length as a (1,) array, then :meth:`shortcuts`; made once)."""
        if "_arrays" not in self.__dict__:
            rotation = self.hand_rotation if self.hand_rotation is not None else np.tile(np.eye(3), (self.n_hands, 1, 1))
            self.__dict__["_arrays"] = tuple(kernel_array(a) for a in (
                self.parent, self.R_place, self.t_place, self.axis, self.revolute, self.column, self.fixed,
                self.hand_joint, self.hand_offset, self.ancestors, rotation, self.orientation_hands,
                self.orientation_reference, np.array([self.orientation_length]), self.shortcuts()))
        return self.__dict__["_arrays"]

    def shortcuts(self) -> np.ndarray:
        """(n_tree, 3) int: for each joint, 1 when its placement rotation is exactly the identity
        (else 0); the coordinate axis i it turns about when it is revolute and its axis is ±e_i
        (:meth:`aligned_axis`, else −1); and that sign (±1; 1 when no coordinate axis). The compiled
        evaluator then takes the parent's rotation as it is and turns two of its columns by the
        joint's angle, instead of the general products and Rodrigues' formula, as the numpy batch
        evaluator does (:func:`pbdqp.kinematics.batch.forward`; the same rotation: the general
        formula's entries for a coordinate axis are these, up to its rounding of c + (1 − c) to 1)."""
        out = np.zeros((len(self.parent), 3), dtype=np.int64)
        out[:, 1], out[:, 2] = -1, 1
        for k in range(len(self.parent)):
            out[k, 0] = int(np.array_equal(self.R_place[k], np.eye(3)))
            i, sign = self.aligned_axis(k)
            if self.revolute[k] and i >= 0:
                out[k, 1], out[k, 2] = i, int(sign)
        return out

    def aligned_axis(self, k: int) -> tuple[int, float]:
        """(i, σ) when joint k's axis is σ e_i exactly (σ = ±1, to 1e-12), else (−1, 0.0).

        A fast path may rotate about e_i by σ q instead of using the general axis; the sign is part
        of the answer, so negative axes are exact.
        """
        a = self.axis[k]
        i = int(np.argmax(np.abs(a)))
        if abs(abs(a[i]) - 1.0) <= 1e-12 and np.all(np.abs(np.delete(a, i)) <= 1e-12):
            return i, float(np.sign(a[i]))
        return -1, 0.0

    def reach(self, lower, upper) -> tuple[np.ndarray, np.ndarray]:
        """Where each hand's chain starts and how far from there the hand can be at most.

        The base of hand h is the origin of its first joint (fixed in the world); its reach is the
        sum of the link offsets after it, the hand offset and the largest travel of each prismatic
        joint on the way (the triangle inequality: no posture within [lower, upper] puts the hand
        farther). Joints held fixed count as links.

        Returns
        -------
        base : (n_hands, 3) metres; reach : (n_hands,) metres
        """
        base, reach = np.empty((self.n_hands, 3)), np.empty(self.n_hands)
        for h in range(self.n_hands):
            chain = [int(k) for k in self.ancestors[h] if k >= 0]
            base[h] = self.t_place[chain[0]]  # the root-most joint: its parent is the root frame
            total = float(np.linalg.norm(self.hand_offset[h]))
            total += sum(float(np.linalg.norm(self.t_place[k])) for k in chain[1:])
            for k in chain:
                if not self.revolute[k]:
                    c = self.column[k]
                    total += abs(self.fixed[k]) if c < 0 else max(abs(lower[c]), abs(upper[c]))
            reach[h] = total
        return base, reach

    def rotation(self, k: int, q) -> np.ndarray:
        """Rot(axis_k, q) by Rodrigues' formula for q of any shape: (..., 3, 3)."""
        q = np.asarray(q, dtype=float)
        K = skew(self.axis[k])
        s, c = np.sin(q)[..., None, None], np.cos(q)[..., None, None]
        return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def skew(a) -> np.ndarray:
    """The (3, 3) matrix [a]ₓ with [a]ₓ b = a × b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])

"""Vectorised forward kinematics and Jacobians of a pinocchio kinematic tree, for batches of configurations.

The tree is read once from the pinocchio model: for every joint its parent, its placement in the
parent joint frame, its type (revolute or prismatic) and its axis (from the joint's motion subspace).
A batch of N configurations is then evaluated with a handful of (N, 3, 3) array products per joint,
instead of N calls into pinocchio. The same description can be evaluated symbolically (casadi).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class JointSpec:
    """One joint of the tree: parent index (−1 for the root), placement, axis and kind."""

    parent: int
    rotation: np.ndarray  # (3, 3) placement rotation in the parent joint frame
    translation: np.ndarray  # (3,) placement translation in the parent joint frame, metres
    axis: np.ndarray  # (3,) unit axis in the joint frame
    revolute: bool
    column: int  # index in θ, or −1 for a joint held at a fixed value
    fixed_value: float
    aligned: int = -1  # 0, 1, 2 when the axis is a coordinate axis (±), else −1
    identity_rotation: bool = False


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class KinematicChain:
    """Batched kinematics of the hand frames of a pinocchio model.

    Parameters
    ----------
    model : pinocchio.Model
    q_index : (n_joints,) int array, pinocchio ``idx_q`` of each entry of θ
    frame_ids : list of int, pinocchio frame ids of the hands
    q_default : (model.nq,) configuration used for the joints that are not in θ
    """

    def __init__(self, model: pin.Model, q_index: np.ndarray, frame_ids: list[int], q_default: np.ndarray):
        column_of = {int(q): c for c, q in enumerate(q_index)}
        self.joints: list[JointSpec] = []
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            if jm.nq != 1:
                raise ValueError(f"joint {model.names[jid]!r} has {jm.nq} coordinates; batched kinematics supports 1-DoF joints")
            jd = jm.createData()
            jm.calc(jd, np.zeros(model.nq))
            S = np.array(jd.S).reshape(6)
            lin, ang = S[:3], S[3:]
            revolute = bool(np.linalg.norm(ang) > 0.5)
            axis = ang if revolute else lin
            placement = model.jointPlacements[jid]
            axis = axis / np.linalg.norm(axis)
            aligned = int(np.argmax(np.abs(axis))) if np.isclose(np.abs(axis).max(), 1.0, atol=1e-12) and axis.max() > 0 else -1
            self.joints.append(JointSpec(
                parent=int(model.parents[jid]) - 1,
                rotation=np.array(placement.rotation),
                translation=np.array(placement.translation),
                axis=axis,
                revolute=revolute,
                column=column_of.get(jm.idx_q, -1),
                fixed_value=float(q_default[jm.idx_q]),
                aligned=aligned,
                identity_rotation=bool(np.allclose(placement.rotation, np.eye(3), atol=0.0)),
            ))
        self.hands = []  # (parent joint index, frame translation, ancestor joint indices)
        for fid in frame_ids:
            frame = model.frames[fid]
            j = int(frame.parentJoint) - 1
            ancestors = []
            k = j
            while k >= 0:
                ancestors.append(k)
                k = self.joints[k].parent
            frame_rot = np.array(frame.placement.rotation)
            self.hands.append((j, np.array(frame.placement.translation), ancestors[::-1], frame_rot))
        self.n_joints = len(q_index)
        self._skews_of = {id(js): _skew(js.axis) for js in self.joints}

    def forward(self, theta: np.ndarray, jacobian: bool = False):
        """Hand positions (N, 3 n_hands) and, if asked, Jacobians (N, 3 n_hands, n_joints) for θ (N, n_joints).

        Rotations are kept as three column arrays (N, 3); a joint about a coordinate axis rotates two
        of them (four multiply-adds), any other joint goes through a general 3 × 3 product.
        """
        N = theta.shape[0]
        cols_list, ps = [], []
        for js in self.joints:
            q = theta[:, js.column] if js.column >= 0 else np.full(N, js.fixed_value)
            if js.parent >= 0:
                cols, pp = cols_list[js.parent], ps[js.parent]
                p = pp.copy()
                for k in range(3):
                    if js.translation[k] != 0.0:
                        p += cols[k] * js.translation[k]
                if not js.identity_rotation:
                    cols = [sum(cols[i] * js.rotation[i, k] for i in range(3)) for k in range(3)]
            else:
                p = np.broadcast_to(js.translation, (N, 3)).copy()
                cols = [np.broadcast_to(js.rotation[:, k], (N, 3)) for k in range(3)]
            if js.revolute:
                c, s = np.cos(q)[:, None], np.sin(q)[:, None]
                if js.aligned >= 0:
                    b, d = (js.aligned + 1) % 3, (js.aligned + 2) % 3
                    new = list(cols)
                    new[b] = c * cols[b] + s * cols[d]
                    new[d] = c * cols[d] - s * cols[b]
                    cols = new
                else:
                    Rj = np.eye(3) + s[:, :, None] * self._skews_of[id(js)] + (1 - c)[:, :, None] * (self._skews_of[id(js)] @ self._skews_of[id(js)])
                    cols = [sum(cols[i] * Rj[:, i, k][:, None] for i in range(3)) for k in range(3)]
            else:
                p = p + sum(cols[i] * js.axis[i] for i in range(3)) * q[:, None]
            cols_list.append(cols)
            ps.append(p)
        x = np.empty((N, 3 * len(self.hands)))
        J = np.zeros((N, 3 * len(self.hands), self.n_joints)) if jacobian else None
        for h, (j, pf, ancestors, _) in enumerate(self.hands):
            ph = ps[j] + sum(cols_list[j][k] * pf[k] for k in range(3) if pf[k] != 0.0)
            x[:, 3 * h: 3 * h + 3] = ph
            if jacobian:
                for k in ancestors:
                    js = self.joints[k]
                    if js.column < 0:
                        continue
                    cols = cols_list[k]
                    a = cols[js.aligned] if js.aligned >= 0 else sum(cols[i] * js.axis[i] for i in range(3))
                    if js.revolute:
                        r = ph - ps[k]
                        J[:, 3 * h, js.column] = a[:, 1] * r[:, 2] - a[:, 2] * r[:, 1]
                        J[:, 3 * h + 1, js.column] = a[:, 2] * r[:, 0] - a[:, 0] * r[:, 2]
                        J[:, 3 * h + 2, js.column] = a[:, 0] * r[:, 1] - a[:, 1] * r[:, 0]
                    else:
                        J[:, 3 * h: 3 * h + 3, js.column] = a
        return x, J

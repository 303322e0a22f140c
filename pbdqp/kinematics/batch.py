"""The batch evaluator of a :class:`KinematicTree`: hand positions and Jacobians for N configurations
with a handful of (N, 3) array products per joint instead of N calls into pinocchio."""

from __future__ import annotations

import numpy as np

from . import so3
from .tree import KinematicTree


def _chain(tree: KinematicTree, theta: np.ndarray):
    """Every joint frame of a batch: (rotation columns, origins) per joint, each (N, 3)."""
    N = theta.shape[0]
    cols_of, p_of = [], []
    for k in range(len(tree.parent)):
        q = theta[:, tree.column[k]] if tree.column[k] >= 0 else np.full(N, tree.fixed[k])
        par, R_place, t = tree.parent[k], tree.R_place[k], tree.t_place[k]
        if par >= 0:
            cols, p = cols_of[par], p_of[par].copy()
            for i in range(3):
                if t[i] != 0.0:
                    p += cols[i] * t[i]
            if not np.array_equal(R_place, np.eye(3)):
                cols = [sum(cols[i] * R_place[i, c] for i in range(3)) for c in range(3)]
        else:
            p = np.broadcast_to(t, (N, 3)).copy()
            cols = [np.broadcast_to(R_place[:, c], (N, 3)) for c in range(3)]
        if tree.revolute[k]:
            i, sign = tree.aligned_axis(k)
            if i >= 0:
                c_, s_ = np.cos(q)[:, None], sign * np.sin(q)[:, None]
                b, d = (i + 1) % 3, (i + 2) % 3
                cols = list(cols)
                cols[b], cols[d] = c_ * cols[b] + s_ * cols[d], c_ * cols[d] - s_ * cols[b]
            else:
                Rj = tree.rotation(k, q)
                cols = [sum(cols[i] * Rj[:, i, c][:, None] for i in range(3)) for c in range(3)]
        else:
            p = p + sum(cols[i] * tree.axis[k, i] for i in range(3)) * q[:, None]
        cols_of.append(cols)
        p_of.append(p)
    return cols_of, p_of


def forward(tree: KinematicTree, theta: np.ndarray, jacobian: bool = False, orientation: bool = False):
    """Hand coordinates x and, if asked, their Jacobians for a batch of configurations.

    Parameters
    ----------
    tree : KinematicTree
    theta : (N, n_joints) array, radians (metres for prismatic joints)
    jacobian : bool
    orientation : bool, also the hand frames' rotations and (with ``jacobian``) the angular rows

    Returns
    -------
    x : (N, n_x) the hand positions, metres, hands stacked in order, then the orientation
        coordinates of the hands held in orientation (:func:`pbdqp.kinematics.so3.coordinates`)
    J : (N, n_x, n_joints) ∂x/∂θ (LOCAL_WORLD_ALIGNED linear rows, then the orientation rows), or None
    with ``orientation`` also R : (N, n_hands, 3, 3), the hand frames' rotations (world ← hand),
    and Jw : (N, 3 n_hands, n_joints), the angular rows ω = Jw θ̇ in world axes (None without
    ``jacobian``)

    Notes
    -----
    Rotations are kept as three world-frame column arrays (N, 3). A joint whose axis is σ e_i
    (:meth:`KinematicTree.aligned_axis`, σ = ±1) rotates two columns by σ q; any other axis goes
    through Rodrigues' formula. Both are exact for any sign.
    """
    N = theta.shape[0]
    cols_of, p_of = _chain(tree, theta)
    nh, held = tree.n_hands, tree.orientation_hands
    rotations = orientation or len(held) > 0
    x = np.empty((N, tree.n_x))
    J = np.zeros((N, tree.n_x, tree.n_joints)) if jacobian else None
    Jw = np.zeros((N, 3 * nh, tree.n_joints)) if jacobian and rotations else None
    R = np.empty((N, nh, 3, 3)) if rotations else None
    for h in range(nh):
        j, offset = tree.hand_joint[h], tree.hand_offset[h]
        ph = p_of[j] + sum(cols_of[j][i] * offset[i] for i in range(3) if offset[i] != 0.0)
        x[:, 3 * h: 3 * h + 3] = ph
        if rotations:
            Rj = np.stack(cols_of[j], axis=-1)  # (N, 3, 3), columns = the joint frame's axes
            R[:, h] = Rj @ tree.hand_rotation[h]
        if not jacobian:
            continue
        for k in tree.ancestors[h]:
            if k < 0 or tree.column[k] < 0:
                continue
            a = sum(cols_of[k][i] * tree.axis[k, i] for i in range(3))  # world axis
            col = tree.column[k]
            if tree.revolute[k]:
                J[:, 3 * h: 3 * h + 3, col] += np.cross(a, ph - p_of[k])
                if Jw is not None:
                    Jw[:, 3 * h: 3 * h + 3, col] += a
            else:
                J[:, 3 * h: 3 * h + 3, col] += a
    if len(held):
        Jw_held = None if Jw is None else Jw.reshape(N, nh, 3, -1)[:, held]
        x[:, 3 * nh:], J_phi = so3.coordinates(R[:, held], tree.orientation_reference, tree.orientation_length, Jw_held)
        if jacobian:
            J[:, 3 * nh:] = J_phi
    if orientation:
        return x, J, R, Jw
    return x, J

"""The compiled evaluator of a :class:`~pbdqp.kinematics.tree.KinematicTree` (numba): scalar loops
over the tree's arrays for one configuration, called from inside compiled rollouts."""

from __future__ import annotations

import numpy as np

try:
    import numba
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    numba = None


def available() -> bool:
    """Whether compiled code can be used (numba imports)."""
    return numba is not None


if numba is not None:

    @njit(cache=True, fastmath=False)
    def hand_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                    ancestors, R, p, x, J, M, Rj):
        """Hand positions x (3 n_hands,) and Jacobian J (3 n_hands, n_joints) of one θ, written into the
        work arrays R (n_tree, 3, 3), p (n_tree, 3), x, J, M (3, 3), Rj (3, 3); the tree as
        :meth:`KinematicTree.arrays` gives it. General axes (Rodrigues), any sign; prismatic joints."""
        nj = parent.shape[0]
        for k in range(nj):
            q = theta[column[k]] if column[k] >= 0 else fixed[k]
            par = parent[k]
            # Rp @ R_place, pp + Rp @ t
            for a in range(3):
                if par >= 0:
                    s = p[par, a]
                    for b in range(3):
                        s += R[par, a, b] * t_place[k, b]
                    p[k, a] = s
                else:
                    p[k, a] = t_place[k, a]
            for a in range(3):
                for b in range(3):
                    if par >= 0:
                        s = 0.0
                        for c in range(3):
                            s += R[par, a, c] * R_place[k, c, b]
                        M[a, b] = s
                    else:
                        M[a, b] = R_place[k, a, b]
            if revolute[k]:
                ux, uy, uz = axis[k, 0], axis[k, 1], axis[k, 2]
                c, s_ = np.cos(q), np.sin(q)
                C = 1.0 - c
                Rj[0, 0] = c + ux * ux * C
                Rj[0, 1] = ux * uy * C - uz * s_
                Rj[0, 2] = ux * uz * C + uy * s_
                Rj[1, 0] = uy * ux * C + uz * s_
                Rj[1, 1] = c + uy * uy * C
                Rj[1, 2] = uy * uz * C - ux * s_
                Rj[2, 0] = uz * ux * C - uy * s_
                Rj[2, 1] = uz * uy * C + ux * s_
                Rj[2, 2] = c + uz * uz * C
                for a in range(3):
                    for b in range(3):
                        s = 0.0
                        for cc in range(3):
                            s += M[a, cc] * Rj[cc, b]
                        R[k, a, b] = s
            else:
                for a in range(3):
                    s = 0.0
                    for b in range(3):
                        R[k, a, b] = M[a, b]
                        s += M[a, b] * axis[k, b]
                    p[k, a] += s * q
        nh = hand_joint.shape[0]
        J[:, :] = 0.0
        for h in range(nh):
            j = hand_joint[h]
            for a in range(3):
                s = p[j, a]
                for b in range(3):
                    s += R[j, a, b] * hand_offset[h, b]
                x[3 * h + a] = s
            for i in range(ancestors.shape[1]):
                k = ancestors[h, i]
                if k < 0 or column[k] < 0:
                    continue
                w0 = R[k, 0, 0] * axis[k, 0] + R[k, 0, 1] * axis[k, 1] + R[k, 0, 2] * axis[k, 2]
                w1 = R[k, 1, 0] * axis[k, 0] + R[k, 1, 1] * axis[k, 1] + R[k, 1, 2] * axis[k, 2]
                w2 = R[k, 2, 0] * axis[k, 0] + R[k, 2, 1] * axis[k, 1] + R[k, 2, 2] * axis[k, 2]
                col = column[k]
                if revolute[k]:
                    r0 = x[3 * h] - p[k, 0]
                    r1 = x[3 * h + 1] - p[k, 1]
                    r2 = x[3 * h + 2] - p[k, 2]
                    J[3 * h, col] = w1 * r2 - w2 * r1
                    J[3 * h + 1, col] = w2 * r0 - w0 * r2
                    J[3 * h + 2, col] = w0 * r1 - w1 * r0
                else:
                    J[3 * h, col] = w0
                    J[3 * h + 1, col] = w1
                    J[3 * h + 2, col] = w2

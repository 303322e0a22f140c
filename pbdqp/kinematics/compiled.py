"""The compiled evaluator of a :class:`~pbdqp.kinematics.tree.KinematicTree` (numba): scalar loops
over the tree's arrays for one configuration, called from inside compiled rollouts."""

from __future__ import annotations

import numpy as np

from .so3 import SMALL

try:
    import numba
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    numba = None


def available() -> bool:
    """Whether compiled code can be used (numba imports)."""
    return numba is not None


def kernel_array(a, dtype=None) -> np.ndarray:
    """``a`` as the compiled kernels take every array: C-contiguous and writeable (a copy when it is
    not). numba compiles one specialisation per argument type, and a read-only or strided array is
    another type: an installation's first run would compile the whole rollout again for it."""
    if type(a) is np.ndarray and a.flags.c_contiguous and a.flags.writeable and (dtype is None or a.dtype == dtype):
        return a  # already so (the common case: no call into np.require, which costs ~2 µs)
    return np.require(a, dtype=dtype, requirements=("C", "W"))


if numba is not None:

    #: numba's options for a compiled function that creates no array (it reads and writes the arrays
    #: it is given, as every function of the controller's step does): cached, numpy's error model,
    #: and no reference counting. numba counts the references to every array a function holds with
    #: atomic increments and decrements, and its pruning pass leaves the pairs that a branch splits
    #: (numba issue #2350): before, they took 15 % of one reproduce() call (perf) and half a
    #: microsecond of each step's check of the nine joints' bounds. ``_nrt`` is numba's own flag for
    #: it (not documented, present since numba 0.19); were it gone, these compile with the counting.
    #: A function that allocates keeps numba's default (it must count).
    IN_PLACE = dict(cache=True, error_model="numpy", **({"_nrt": False} if hasattr(numba.core.cpu.CPUTargetOptions, "_nrt") else {}))

    @njit(**IN_PLACE)
    def log(M):
        """Log(M) of one rotation matrix M (3, 3) as three floats (the branches of
        :func:`pbdqp.kinematics.so3.log`, tested equal to it)."""
        cos = min(max((M[0, 0] + M[1, 1] + M[2, 2] - 1.0) / 2.0, -1.0), 1.0)
        a = np.arccos(cos)
        w0, w1, w2 = M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]
        if a < SMALL:
            scale = 0.5 + a * a / 12.0
            return scale * w0, scale * w1, scale * w2
        if np.pi - a < 1e-4:  # a half turn: the axis from the symmetric part, its sign from the skew part
            best, idx = -1.0, 0
            for i in range(3):
                if M[i, i] - cos > best:
                    best, idx = M[i, i] - cos, i
            n0 = 0.5 * (M[0, idx] + M[idx, 0]) - (cos if idx == 0 else 0.0)
            n1 = 0.5 * (M[1, idx] + M[idx, 1]) - (cos if idx == 1 else 0.0)
            n2 = 0.5 * (M[2, idx] + M[idx, 2]) - (cos if idx == 2 else 0.0)
            norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            sign = -1.0 if n0 * w0 + n1 * w1 + n2 * w2 < 0 else 1.0
            return sign * a * n0 / norm, sign * a * n1 / norm, sign * a * n2 / norm
        scale = a / (2.0 * np.sin(a))
        return scale * w0, scale * w1, scale * w2

    @njit(**IN_PLACE)
    def left_jacobian_inverse(p0, p1, p2, out):
        """J_l(φ)⁻¹ (3, 3) of φ = (p0, p1, p2) into ``out``: (1 − D a²) I − ½[φ]ₓ + D φφᵀ (the formula of
        :func:`pbdqp.kinematics.so3.left_jacobian_inverse` with [φ]ₓ² = φφᵀ − a² I)."""
        a2 = p0 * p0 + p1 * p1 + p2 * p2
        a = np.sqrt(a2)
        D = 1.0 / 12.0 + a2 / 720.0 if a < SMALL else 1.0 / a2 - (1.0 + np.cos(a)) / (2.0 * a * np.sin(a))
        phi = (p0, p1, p2)
        for i in range(3):
            for j in range(3):
                out[i, j] = D * phi[i] * phi[j] + (1.0 - D * a2 if i == j else 0.0)
        out[0, 1] += 0.5 * p2
        out[1, 0] -= 0.5 * p2
        out[0, 2] -= 0.5 * p1
        out[2, 0] += 0.5 * p1
        out[1, 2] += 0.5 * p0
        out[2, 1] -= 0.5 * p0

    @njit(**IN_PLACE)
    def orientation_row(Rh, ref, length, x, row, T):
        """The orientation coordinates of one hand, x[row:row + 3] = L Log(refᵀ Rh), and T (3, 3) =
        L J_l(φ)⁻¹ refᵀ, the map from the hand's angular velocity (world axes) to their rates: the
        hand's Jacobian rows are T Jw (:func:`pbdqp.kinematics.so3.coordinates`). Rh (3, 3) is
        used as work space (overwritten)."""
        for a in range(3):
            for b in range(3):
                T[a, b] = ref[0, a] * Rh[0, b] + ref[1, a] * Rh[1, b] + ref[2, a] * Rh[2, b]
        p0, p1, p2 = log(T)
        x[row], x[row + 1], x[row + 2] = length * p0, length * p1, length * p2
        left_jacobian_inverse(p0, p1, p2, Rh)
        for a in range(3):
            for b in range(3):
                T[a, b] = length * (Rh[a, 0] * ref[b, 0] + Rh[a, 1] * ref[b, 1] + Rh[a, 2] * ref[b, 2])

    @njit(cache=True, error_model="numpy")  # it allocates its work arrays
    def coordinates(R, Jw, reference, length, x, J):
        """:func:`pbdqp.kinematics.so3.coordinates` for one configuration, written into x (3 m,) and
        J (3 m, n_joints): R (m, 3, 3) hand rotations, Jw (m, 3, n_joints) their angular rows,
        reference (m, 3, 3), length L. (Tested equal to the numpy formula.)"""
        Rh, T = np.empty((3, 3)), np.empty((3, 3))
        for i in range(R.shape[0]):
            for a in range(3):  # element by element: an array assignment costs numba seconds to compile
                for c in range(3):
                    Rh[a, c] = R[i, a, c]
            orientation_row(Rh, reference[i], length, x, 3 * i, T)
            for a in range(3):
                for c in range(Jw.shape[2]):
                    J[3 * i + a, c] = T[a, 0] * Jw[i, 0, c] + T[a, 1] * Jw[i, 1, c] + T[a, 2] * Jw[i, 2, c]

    @njit(**IN_PLACE)
    def joint_axis(R, axis, k):
        """Joint k's axis in world axes, R[k] axis[k], as three floats (R (n_tree, 3, 3) the joints' rotations)."""
        return (R[k, 0, 0] * axis[k, 0] + R[k, 0, 1] * axis[k, 1] + R[k, 0, 2] * axis[k, 2],
                R[k, 1, 0] * axis[k, 0] + R[k, 1, 1] * axis[k, 1] + R[k, 1, 2] * axis[k, 2],
                R[k, 2, 0] * axis[k, 0] + R[k, 2, 1] * axis[k, 1] + R[k, 2, 2] * axis[k, 2])

    @njit(**IN_PLACE, fastmath=False)
    def hand_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                        ancestors, hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj):
        """Hand coordinates x (n_x,) and Jacobian J (n_x, n_joints) of one θ, written into the work
        arrays R (n_tree, 3, 3), p (n_tree, 3), x, J, M (3, 3), Rj (3, 3); the tree as
        :meth:`KinematicTree.arrays` gives it. General axes (Rodrigues), any sign; prismatic joints;
        the orientation rows of the hands ``held`` in orientation after the positions
        (:func:`pbdqp.kinematics.so3.coordinates`). The joints whose placement rotation is the
        identity, or whose axis is a coordinate axis (``shortcut``, :meth:`KinematicTree.shortcuts`),
        skip that product or turn two columns of the rotation (a third of the step's kinematics on
        HOAP-2, whose joints are all so)."""
        nj = parent.shape[0]
        for k in range(nj):
            q = theta[column[k]] if column[k] >= 0 else fixed[k]
            par = parent[k]
            if par >= 0:  # pp + Rp @ t, Rp @ R_place
                for a in range(3):
                    s = p[par, a]
                    for b in range(3):
                        s += R[par, a, b] * t_place[k, b]
                    p[k, a] = s
                if shortcut[k, 0] == 1:  # R_place = I: Rp itself
                    for a in range(3):
                        for b in range(3):
                            M[a, b] = R[par, a, b]
                else:
                    for a in range(3):
                        for b in range(3):
                            s = 0.0
                            for c in range(3):
                                s += R[par, a, c] * R_place[k, c, b]
                            M[a, b] = s
            else:
                for a in range(3):
                    p[k, a] = t_place[k, a]
                    for b in range(3):
                        M[a, b] = R_place[k, a, b]
            ax = shortcut[k, 1]
            if ax >= 0:  # about ±e_ax: column ax kept, the other two turned by ±q
                c, s_ = np.cos(q), shortcut[k, 2] * np.sin(q)
                i1, i2 = (ax + 1) % 3, (ax + 2) % 3
                for a in range(3):
                    m1, m2 = M[a, i1], M[a, i2]
                    R[k, a, ax] = M[a, ax]
                    R[k, a, i1] = c * m1 + s_ * m2
                    R[k, a, i2] = c * m2 - s_ * m1
            elif revolute[k]:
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
            if j < 0:  # a frame fixed to the world (joint −1, as points_on_joints reads it): its placement
                for a in range(3):
                    x[3 * h + a] = hand_offset[h, a]
                continue  # no ancestor: its rows stay 0
            for a in range(3):
                s = p[j, a]
                for b in range(3):
                    s += R[j, a, b] * hand_offset[h, b]
                x[3 * h + a] = s
            for i in range(ancestors.shape[1]):
                k = ancestors[h, i]
                if k < 0 or column[k] < 0:
                    continue
                ax = shortcut[k, 1]
                if ax >= 0:  # R a for a = ±e_ax: ± its column
                    sg = float(shortcut[k, 2])
                    w0, w1, w2 = sg * R[k, 0, ax], sg * R[k, 1, ax], sg * R[k, 2, ax]
                else:
                    w0, w1, w2 = joint_axis(R, axis, k)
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
        for i in range(held.shape[0]):  # x_φ = L Log(R_refᵀ R_h), ẋ_φ = L J_l(φ)⁻¹ R_refᵀ ω
            h = held[i]
            j = hand_joint[h]
            for a in range(3):
                for b in range(3):
                    Rj[a, b] = R[j, a, 0] * hand_rotation[h, 0, b] + R[j, a, 1] * hand_rotation[h, 1, b] + R[j, a, 2] * hand_rotation[h, 2, b]
            row = 3 * nh + 3 * i
            orientation_row(Rj, reference[i], length[0], x, row, M)
            for c in range(ancestors.shape[1]):
                k = ancestors[h, c]
                if k < 0 or column[k] < 0 or not revolute[k]:
                    continue
                w0, w1, w2 = joint_axis(R, axis, k)
                for a in range(3):
                    J[row + a, column[k]] = M[a, 0] * w0 + M[a, 1] * w1 + M[a, 2] * w2

    @njit(**IN_PLACE)
    def points_on_joints(R, p, joint, local, out):
        """World positions out (B, 3) of points given in their joints' frames, local (B, 3), from the
        joint frames R (n_tree, 3, 3), p (n_tree, 3) :func:`hand_kinematics` leaves; joint −1: the world."""
        for b in range(joint.shape[0]):
            k = joint[b]
            for a in range(3):
                if k < 0:
                    out[b, a] = local[b, a]
                else:
                    out[b, a] = p[k, a] + R[k, a, 0] * local[b, 0] + R[k, a, 1] * local[b, 1] + R[k, a, 2] * local[b, 2]

    @njit(**IN_PLACE)
    def add_point_gradient(k, c, nrm, scale, R, p, parent, axis, revolute, column, g):
        """g (n_joints,) += scale · nᵀ ∂c/∂θ for a world point c (3,) carried by tree joint k (−1: the
        world, nothing added): each joint j of θ on the way to the root turns c about its axis
        w_j = R_j axis_j (revolute: ∂c/∂θ_j = w_j × (c − p_j)) or slides it along w_j (prismatic)."""
        while k >= 0:
            col = column[k]
            if col >= 0:
                w0, w1, w2 = joint_axis(R, axis, k)
                if revolute[k]:
                    r0, r1, r2 = c[0] - p[k, 0], c[1] - p[k, 1], c[2] - p[k, 2]
                    g[col] += scale * (nrm[0] * (w1 * r2 - w2 * r1) + nrm[1] * (w2 * r0 - w0 * r2) + nrm[2] * (w0 * r1 - w1 * r0))
                else:
                    g[col] += scale * (nrm[0] * w0 + nrm[1] * w1 + nrm[2] * w2)
            k = parent[k]

"""Any frame's pose and Jacobian, and the SE(3) logarithm with its Jacobian, compiled (numba).

A frame task (:class:`pbdqp.qp.FrameTask`) drives e = log₆(T_t⁻¹ T(θ)) to zero with the Jacobian
Jlog₆(E) J_local. On the Python path these come from pinocchio (``pin.log6``, ``pin.Jlog6``,
``getFrameJacobian(..., LOCAL)``); here they are written for the compiled task step from the
formulas of the SE(3) logarithm (Sola et al., *A micro Lie theory*, and pinocchio's conventions:
linear coordinates first), tested equal to pinocchio's:

- log₃: the rotation's angle-axis φ (θ = |φ|), :func:`pbdqp.kinematics.compiled.log`;
- log₆(R, p) = (V(φ)⁻¹ p, φ), V⁻¹ p = α p − ½ φ × p + β (φ·p) φ with
  α = θ sin θ / (2 (1 − cos θ)), β = 1/θ² − sin θ / (2 θ (1 − cos θ)) (series below 1e-4 rad);
- Jlog₃(φ) = β φφᵀ + α I + ½ [φ]ₓ;
- Jlog₆ = [[Jlog₃, B], [0, Jlog₃]], B = C Jlog₃ with
  C = (β′ (φ·p)) φφᵀ − (θ² β′ + 2β) p φᵀ + β φ pᵀ + β (φ·p) I + ½ [p]ₓ, β′ = (dβ/dθ)/θ.

The frames' poses come from a :class:`~pbdqp.kinematics.tree.KinematicTree` whose "hands" are the
frames (:meth:`pbdqp.Robot.frame_tree`): their world rotation R_j · R_frame, their position, and
their Jacobian in their own axes (pinocchio's LOCAL): [Rᵀ J_v; Rᵀ J_ω].
"""

from __future__ import annotations

import numpy as np

from . import compiled

#: rad: below this angle the SE(3) logarithm's coefficients are their Taylor series. The closed forms
#: lose eps/θ² (β) and eps/θ⁴ (β′) to cancellation, the series (to θ⁴) its θ⁶ term: at 0.01 rad both
#: are below 1e-12 where they enter (β′ multiplies terms of order θ²). (pinocchio switches at about
#: 1e-5 rad, where its closed form for β′ has lost every digit: its Jlog₆ is off by up to 1e-4 near
#: 1e-4 rad; compared with finite differences, this one is not.)
SERIES = 1e-2

if compiled.available():
    from numba import njit

    from .compiled import IN_PLACE, hand_kinematics, joint_axis, log

    @njit(**IN_PLACE)
    def coefficients(theta):
        """(α, β, β′) of the SE(3) logarithm at angle θ (module docstring; the series below :data:`SERIES`)."""
        if theta < SERIES:
            t2 = theta * theta
            return (1.0 - t2 / 12.0 - t2 * t2 / 720.0 - t2 * t2 * t2 / 30240.0, 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
                    1.0 / 360.0 + t2 / 7560.0 + t2 * t2 / 201600.0)
        st, ct = np.sin(theta), np.cos(theta)
        t2 = theta * theta
        half = 1.0 / (2.0 * (1.0 - ct))
        alpha = theta * st * half
        beta = 1.0 / t2 - st / theta * half
        beta_dot = -2.0 / (t2 * t2) + (1.0 + st / theta) / t2 * half
        return alpha, beta, beta_dot

    @njit(**IN_PLACE)
    def log6(R, p, e):
        """e (6,) = log₆ of the pose (R (3, 3), p (3,)): linear part first (module docstring)."""
        w0, w1, w2 = log(R)
        theta = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        alpha, beta, _ = coefficients(theta)
        wp = w0 * p[0] + w1 * p[1] + w2 * p[2]
        c0 = w1 * p[2] - w2 * p[1]
        c1 = w2 * p[0] - w0 * p[2]
        c2 = w0 * p[1] - w1 * p[0]
        e[0] = alpha * p[0] - 0.5 * c0 + beta * wp * w0
        e[1] = alpha * p[1] - 0.5 * c1 + beta * wp * w1
        e[2] = alpha * p[2] - 0.5 * c2 + beta * wp * w2
        e[3], e[4], e[5] = w0, w1, w2

    @njit(**IN_PLACE)
    def jlog6(R, p, out, C):
        """out (6, 6) = Jlog₆ of the pose (R, p) (module docstring); C (3, 3) work space."""
        w0, w1, w2 = log(R)
        w = (w0, w1, w2)
        theta = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        alpha, beta, beta_dot = coefficients(theta)
        for a in range(6):
            for b in range(6):
                out[a, b] = 0.0
        for a in range(3):  # Jlog₃ in both diagonal blocks
            for b in range(3):
                v = beta * w[a] * w[b] + (alpha if a == b else 0.0)
                out[a, b] = v
                out[3 + a, 3 + b] = v
        out[0, 1] -= 0.5 * w2
        out[1, 0] += 0.5 * w2
        out[0, 2] += 0.5 * w1
        out[2, 0] -= 0.5 * w1
        out[1, 2] -= 0.5 * w0
        out[2, 1] += 0.5 * w0
        for a in range(3):
            for b in range(3):
                out[3 + a, 3 + b] = out[a, b]
        wp = w0 * p[0] + w1 * p[1] + w2 * p[2]
        t2 = theta * theta
        for a in range(3):
            for b in range(3):
                C[a, b] = beta_dot * wp * w[a] * w[b] - (t2 * beta_dot + 2.0 * beta) * p[a] * w[b] + beta * w[a] * p[b] \
                    + (beta * wp if a == b else 0.0)
        C[0, 1] -= 0.5 * p[2]
        C[1, 0] += 0.5 * p[2]
        C[0, 2] += 0.5 * p[1]
        C[2, 0] -= 0.5 * p[1]
        C[1, 2] -= 0.5 * p[0]
        C[2, 1] += 0.5 * p[0]
        for a in range(3):  # B = C Jlog₃
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += C[a, c] * out[c, b]
                out[a, 3 + b] = s

    @njit(**IN_PLACE, fastmath=False)
    def frame_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                         hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj, Rf, Jl):
        """The poses and local Jacobians of a frame tree's frames at one θ: Rf (k, 3, 3) world ←
        frame, x (3k,) their positions, Jl (k, 6, n_joints) their Jacobians in their own axes
        ([Rfᵀ J_v; Rfᵀ J_ω]); R, p, J, M, Rj work arrays as :func:`pbdqp.kinematics.compiled.hand_kinematics`
        takes them (J (3k, n_joints): the frames' linear rows, world axes)."""
        hand_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                        hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj)
        n = J.shape[1]
        for h in range(hand_joint.shape[0]):
            j = hand_joint[h]
            for a in range(3):
                for b in range(3):  # joint −1, the world (a frame fixed to it, the base link's): its placement
                    Rf[h, a, b] = hand_rotation[h, a, b] if j < 0 else R[j, a, 0] * hand_rotation[h, 0, b] \
                        + R[j, a, 1] * hand_rotation[h, 1, b] + R[j, a, 2] * hand_rotation[h, 2, b]
            for a in range(6):
                for c in range(n):
                    Jl[h, a, c] = 0.0
            for c in range(n):  # linear rows in the frame's axes: Rfᵀ J_v
                for a in range(3):
                    Jl[h, a, c] = Rf[h, 0, a] * J[3 * h, c] + Rf[h, 1, a] * J[3 * h + 1, c] + Rf[h, 2, a] * J[3 * h + 2, c]
            for i in range(ancestors.shape[1]):  # angular rows: Rfᵀ ω of each revolute ancestor's axis
                k = ancestors[h, i]
                if k < 0 or column[k] < 0 or not revolute[k]:
                    continue
                w0, w1, w2 = joint_axis(R, axis, k)
                col = column[k]
                for a in range(3):
                    Jl[h, 3 + a, col] += Rf[h, 0, a] * w0 + Rf[h, 1, a] * w1 + Rf[h, 2, a] * w2


def frame_work(tree, n_joints: int) -> tuple:
    """The work arrays of :func:`frame_kinematics` for ``tree``: R, p, x, J, M, Rj, Rf, Jl."""
    nt, k = len(tree.parent), tree.n_hands
    return (np.empty((nt, 3, 3)), np.empty((nt, 3)), np.empty(3 * k), np.empty((3 * k, n_joints)), np.empty((3, 3)),
            np.empty((3, 3)), np.empty((k, 3, 3)), np.empty((k, 6, n_joints)))

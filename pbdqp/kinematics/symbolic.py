"""The casadi evaluator of a :class:`~pbdqp.kinematics.tree.KinematicTree`: hand positions and
Jacobians as a symbolic function (the ``pin`` wheel has no ``pinocchio.casadi``)."""

from __future__ import annotations

import casadi as ca

from .tree import skew


def casadi_kinematics(robot) -> ca.Function:
    """A casadi Function θ (n_joints,) → (x (n_x,), J (n_x, n_joints)) of the robot's hand coordinates
    (positions, then the orientation coordinates of the hands held in orientation).

    Built from ``robot.tree`` with the conventions of :mod:`pbdqp.kinematics.tree`; units as there.
    """
    tree = robot.tree
    theta = ca.SX.sym("theta", tree.n_joints)
    Rs, ps = [], []
    for k in range(len(tree.parent)):
        q = theta[int(tree.column[k])] if tree.column[k] >= 0 else float(tree.fixed[k])
        par = int(tree.parent[k])
        Rp, pp = (Rs[par], ps[par]) if par >= 0 else (ca.SX.eye(3), ca.SX.zeros(3))
        p = pp + ca.mtimes(Rp, ca.DM(tree.t_place[k]))
        R = ca.mtimes(Rp, ca.DM(tree.R_place[k]))
        if tree.revolute[k]:
            K = ca.DM(skew(tree.axis[k]))
            R = ca.mtimes(R, ca.SX.eye(3) + ca.sin(q) * K + (1 - ca.cos(q)) * ca.mtimes(K, K))
        else:
            p = p + ca.mtimes(R, ca.DM(tree.axis[k])) * q
        Rs.append(R)
        ps.append(p)
    rows = [ps[j] + ca.mtimes(Rs[j], ca.DM(tree.hand_offset[h])) for h, j in enumerate(tree.hand_joint)]
    for i, h in enumerate(tree.orientation_hands):
        R_h = ca.mtimes(Rs[int(tree.hand_joint[h])], ca.DM(tree.hand_rotation[h]))
        rows.append(tree.orientation_length * log(ca.mtimes(ca.DM(tree.orientation_reference[i]).T, R_h)))
    x = ca.vertcat(*rows)
    return ca.Function("hands", [theta], [x, ca.jacobian(x, theta)], ["theta"], ["x", "J"])


def log(M):
    """Log(M) (3,) of a symbolic rotation matrix, smooth near the identity (where the series
    ½(1 + a²/6) w of :func:`pbdqp.kinematics.so3.log` is used, w = the skew part, with both
    branches evaluated at safe values so that derivatives stay finite). Rotations within 1e-4 rad
    of a half turn are not supported here (their axis is ambiguous)."""
    w = ca.vertcat(M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1])
    s2 = ca.sumsqr(w) / 4.0  # sin² a
    cos = (M[0, 0] + M[1, 1] + M[2, 2] - 1.0) / 2.0
    small = ca.logic_and(s2 < 1e-12, cos > 0)
    safe = ca.if_else(small, 1.0, s2)
    sin = ca.sqrt(safe)
    a = ca.atan2(sin, cos)
    scale = ca.if_else(small, 0.5 + s2 / 12.0, a / (2.0 * sin))
    return scale * w

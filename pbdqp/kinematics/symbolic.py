"""The casadi evaluator of a :class:`~pbdqp.kinematics.tree.KinematicTree`: hand positions and
Jacobians as a symbolic function (the ``pin`` wheel has no ``pinocchio.casadi``)."""

from __future__ import annotations

import casadi as ca

from .tree import skew


def casadi_kinematics(robot) -> ca.Function:
    """A casadi Function θ (n_joints,) → (x (3 n_hands,), J (3 n_hands, n_joints)) of the robot's hands.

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
    x = ca.vertcat(*[ps[j] + ca.mtimes(Rs[j], ca.DM(tree.hand_offset[h])) for h, j in enumerate(tree.hand_joint)])
    return ca.Function("hands", [theta], [x, ca.jacobian(x, theta)], ["theta"], ["x", "J"])

"""The sliding step at a blocking obstacle, compiled (numba): where the task pulls a ball of the
robot into an obstacle that its distance row holds it back from, and the constrained step does not
carry the ball along the obstacle's surface by itself, the step's cost gets a push of that ball
along the surface, the way round (:func:`pbdqp.geometry.tangents.way_round`). One home for the
compiled rollout (:mod:`pbdqp.control.kernels.rollout`) and the Python step
(:meth:`pbdqp.qp.Collisions.pushes`).

The rule, per obstacle, at the step's linearisation posture (the anchor: the modulation of a
dynamical system round a convex obstacle, Khansari-Zadeh & Billard, Autonomous Robots 2012, which
keeps the motion's speed and turns its part into the obstacle along the surface):

1. the task's unconstrained step u* (the minimiser of the step's cost, no row) moves the ball's
   centre by v = J_b S u*; the ball within the activation distance whose row d − margin + nᵀv ≥ 0
   it breaks by most is the blocked one, ``cut`` = −(d − margin + nᵀv) > 0 metres (the motion
   into the obstacle the row takes away);
2. the constrained step u (the QP's answer) moves it by J_b S u; when its part along the surface
   is at least ``cut``, the step already slides as fast as it is held back: nothing is added;
3. otherwise the direction t is that tangential part when it is at least a tenth of ``cut`` (the
   way the task itself leans), else :func:`~pbdqp.geometry.tangents.way_round` (the saddle: the
   task pulls straight in);
4. the cost gets ½ w (aᵀu − cut)², a = tᵀ J_b S (the ball's motion along t), w = β aᵀPa / ‖a‖⁴
   (β times the step cost's own curvature along a): the blocked motion turned along the surface.

The QP is then solved again with the same rows, so the margin is kept as before (a pushed step is
long: the rows' shortfall on its arcs is corrected as every step's is,
:func:`pbdqp.kinematics.clearance.arc_corrections`). Local by
nature: between two obstacles whose ways round point at each other, or in a concave corner, the
pushes cancel and the step stays held (the reproduction then says ``blocked``).
"""

from __future__ import annotations

import numpy as np

from . import compiled

#: β of the rule (module docstring): the push's weight against the step cost's own curvature
WEIGHT = 10.0

#: the tangential part of the constrained step, as a fraction of ``cut``, taken as the way the task leans
LEAN = 0.1


if compiled.available():
    from numba import njit

    from ..geometry.distance import ball_to_obstacle
    from ..geometry.tangents import way_round
    from .clearance import distance_count, distance_rows
    from .compiled import add_point_gradient, hand_kinematics

    @njit(**compiled.IN_PLACE)
    def _ball_motion(k, c, R, p, parent, axis, revolute, column, S, u, e, grad, out):
        """out (3,) ← J_b S u, the motion of the point c (3,) carried by tree joint k for the step u
        (n_u,); e (3,), grad (n,) work arrays."""
        for a in range(3):
            e[0], e[1], e[2] = 0.0, 0.0, 0.0
            e[a] = 1.0
            grad[:] = 0.0
            add_point_gradient(k, c, e, 1.0, R, p, parent, axis, revolute, column, grad)
            s = 0.0
            for i in range(grad.shape[0]):
                for j in range(u.shape[0]):
                    s += grad[i] * S[i, j] * u[j]
            out[a] = s

    @njit(**compiled.IN_PLACE)
    def add_pushes(R, p, parent, axis, revolute, column, S, ball_joint, ball_radius, kinds, params, limits, centres, which, dist,
                   G, start, stop, u_star, u, P, q, grad, nrm, work):
        """Adds the rule's push (module docstring) of each obstacle to the step's cost ½uᵀPu − qᵀu:
        P (n_u, n_u) += w a aᵀ, q (n_u,) += w cut a. The step's distance rows start … stop − 1 of G
        (−(∂d/∂θ) S, with their pairs ``which`` and distances ``dist``) as
        :func:`pbdqp.kinematics.clearance.distance_rows` wrote them at the joint frames R, p and the
        balls' centres (B, 3); limits (margin, activation, β, allowance; β = 0: no push); u_star, u
        (n_u,): the unconstrained and the constrained step; grad (n,), nrm (3,), work (15 + n_u,) work
        arrays. Returns the number of pushes added."""
        beta = limits[2]
        if beta <= 0.0:
            return 0
        margin = limits[0]
        v, wc, t, e, best_n, push_row = work[0:3], work[3:6], work[6:9], work[9:12], work[12:15], work[15:]  # push_row: a of _add_push
        pushes = 0
        for ob in range(params.shape[0]):
            best_cut, best_b = 0.0, -1
            for i in range(start, stop):
                if which[i, 1] != -1 - ob:
                    continue
                vn = 0.0  # the ball's motion along the normal by u*: (∂d/∂θ) S u* = −G[i] u*
                for k in range(u_star.shape[0]):
                    vn -= G[i, k] * u_star[k]
                cut = -(dist[i] - margin + vn)
                if cut > best_cut:
                    best_cut, best_b = cut, which[i, 0]
            if best_b < 0:
                continue
            b, cut = best_b, best_cut
            c = centres[b]
            ball_to_obstacle(c[0], c[1], c[2], ball_radius[b], kinds[ob], params[ob], best_n)
            _ball_motion(ball_joint[b], c, R, p, parent, axis, revolute, column, S, u_star, e, grad, v)
            _ball_motion(ball_joint[b], c, R, p, parent, axis, revolute, column, S, u, e, grad, wc)
            s = wc[0] * best_n[0] + wc[1] * best_n[1] + wc[2] * best_n[2]
            for a in range(3):
                t[a] = wc[a] - s * best_n[a]
            along = np.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
            if along >= cut:
                continue  # the constrained step slides as fast as the row holds it back
            if along >= LEAN * cut:
                for a in range(3):
                    t[a] /= along
            elif not way_round(c[0], c[1], c[2], kinds[ob], params[ob], best_n, v, t):
                continue  # no way round (a plane)
            # a = tᵀ J_b S: the ball's motion along t per unit of u
            grad[:] = 0.0
            add_point_gradient(ball_joint[b], c, t, 1.0, R, p, parent, axis, revolute, column, grad)
            pushes += _add_push(grad, S, P, q, beta, cut, push_row)
        return pushes

    @njit(**compiled.IN_PLACE)
    def _add_push(grad, S, P, q, beta, cut, a):
        """P += w a aᵀ, q += w cut a with a = gradᵀ S (grad = tᵀ J_b, the ball's motion along t) and
        w = β aᵀPa / ‖a‖⁴ (a (n_u,): written here). Returns 1, or 0 (nothing added) when the ball
        cannot move along t (a = 0)."""
        nu = S.shape[1]
        aa = 0.0
        for j in range(nu):
            s = 0.0
            for i in range(grad.shape[0]):
                s += grad[i] * S[i, j]
            a[j] = s
            aa += s * s
        if aa <= 1e-24:
            return 0
        aPa = 0.0
        for i in range(nu):
            for j in range(nu):
                aPa += a[i] * P[i, j] * a[j]
        w = beta * aPa / (aa * aa)
        for i in range(nu):
            q[i] += w * cut * a[i]
            for j in range(nu):
                P[i, j] += w * a[i] * a[j]
        return 1

    @njit(cache=True, error_model="numpy")
    def pushes_at(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                  hand_rotation, held, reference, length, shortcut, ball_joint, ball_centre, ball_radius, body_start, body_joint,
                  body_centre, body_radius, obstacle_pairs, kinds, params, self_pairs, limits, S, u_star, u, P, q):
        """:func:`add_pushes` at the posture θ (n_joints,): the kinematics and the step's distance rows
        (:func:`pbdqp.kinematics.clearance.distance_rows`) computed first (what the Python step
        calls, through :meth:`pbdqp.qp.Collisions.pushes`)."""
        n, n_tree, nu = theta.shape[0], parent.shape[0], S.shape[1]
        nx = 3 * hand_joint.shape[0] + 3 * held.shape[0]
        R, p = np.empty((n_tree, 3, 3)), np.empty((n_tree, 3))
        x, J, M, Rj = np.empty(nx), np.empty((nx, n)), np.empty((3, 3)), np.empty((3, 3))
        hand_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                        ancestors, hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj)
        m = distance_count(body_start, obstacle_pairs, self_pairs)
        G, h, which, dist = np.empty((m, nu)), np.empty(m), np.empty((m, 2), dtype=np.int64), np.empty(m)
        centres, grad, nrm = np.empty((ball_joint.shape[0], 3)), np.empty(n), np.empty(3)
        m = distance_rows(R, p, parent, axis, revolute, column, S, ball_joint, ball_centre, ball_radius, body_start, body_joint,
                          body_centre, body_radius, obstacle_pairs, kinds, params, self_pairs, limits, np.zeros(n), False, centres,
                          np.empty((body_joint.shape[0], 3)), grad, nrm, G, h, which, dist, 0)
        return add_pushes(R, p, parent, axis, revolute, column, S, ball_joint, ball_radius, kinds, params, limits, centres, which,
                          dist, G, 0, m, u_star, u, P, q, grad, nrm, np.empty(15 + nu))

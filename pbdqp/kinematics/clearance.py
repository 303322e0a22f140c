"""The clearances of the fitted balls at many postures, compiled (numba): what a motion planner's
validity check and a trajectory's line search ask thousands of times.

For each posture θ_k the joint frames come from the compiled forward kinematics
(:func:`pbdqp.kinematics.compiled.hand_kinematics`), the balls are placed on their joints
(:func:`~pbdqp.kinematics.compiled.points_on_joints`) and each pair's distance is the least over its
balls of :func:`pbdqp.geometry.distance.ball_to_obstacle` (a body against an obstacle) or
:func:`~pbdqp.geometry.distance.ball_to_ball` (two bodies): the closed forms the compiled distance
rows use, tested equal to coal's distances between the same balls
(:meth:`pbdqp.qp.Collisions.clearances` with ``compiled=False``).
"""

from __future__ import annotations

import numpy as np

from ..geometry.distance import ball_to_ball, ball_to_obstacle
from . import compiled

#: how often a greedy step's distance rows are tightened by what its arcs missed
#: (:func:`arc_corrections`), each time followed by the QP again
CORRECTIONS = 2

#: metres: a step whose rows predict every distance at least this far beyond the margin is not
#: checked at the posture it reaches (:func:`arc_corrections`): its arcs cannot bring a ball in
#: (the largest shortfall measured, a pushed step of the Panda at its speed limits: 2.8 mm)
ARC_BAND = 0.005

#: the entries of a distance model's limits after its four (margin, activation, sliding weight,
#: allowance) when it carries a held object (:meth:`pbdqp.qp.Collisions.limits`): where its
#: pairs start among the obstacle pairs, how many, its first and stop steps, how many pairs of the
#: object where it was put down follow
HELD_LIMITS = 5


def skipped_pairs_py(limits, step):
    """(from, to): the obstacle pairs ``from`` ≤ q < ``to`` that give no row at skill step ``step``
    (the aimed step, rounded) of a distance model whose limits (:data:`HELD_LIMITS` after the four)
    carry a held object: its pairs while it is not on the hand, those of the object where it was put
    down before its release (first ≤ step < stop: held; step ≥ stop: put down). (0, 0) without one.
    Plain Python; :func:`skipped_pairs` is its compiled form."""
    if limits.shape[0] < 4 + HELD_LIMITS:
        return 0, 0
    start, n_held, first, stop, n_rest = int(limits[4]), int(limits[5]), limits[6], limits[7], int(limits[8])
    if first <= step < stop:  # on the hand: the put-down object's pairs are not yet
        return start + n_held, start + n_held + n_rest
    if step >= stop:  # put down: the hand no longer holds it
        return start, start + n_held
    return start, start + n_held + n_rest  # not yet picked up


skipped_pairs = skipped_pairs_py

if compiled.available():
    from numba import njit

    skipped_pairs = njit(cache=True)(skipped_pairs_py)

    from .compiled import add_point_gradient, hand_kinematics, points_on_joints

    @njit(**compiled.IN_PLACE)
    def write_distance_row(grad, S, lag, gap, hold, G, h, m):
        """Row m of G u ≤ h from a distance's gradient grad = ∂d/∂θ (n,): G[m] = −gradᵀ S and
        h[m] = gap (gap = d − margin), in a controller step (``hold``) max(gap, grad · lag): a
        posture within the margin holds the last command, going no deeper
        (:meth:`pbdqp.qp.Collisions.inequalities`)."""
        for a in range(S.shape[1]):
            s = 0.0
            for i in range(grad.shape[0]):
                s += grad[i] * S[i, a]
            G[m, a] = -s
        if not hold:
            h[m] = gap
            return
        s = 0.0
        for i in range(lag.shape[0]):
            s += grad[i] * lag[i]
        h[m] = max(gap, s)

    @njit(**compiled.IN_PLACE)
    def distance_count(body_start, obstacle_pairs, self_pairs):
        """The most rows :func:`distance_rows` can write: a ball per obstacle pair, a pair of balls per self pair."""
        m = 0
        for q in range(obstacle_pairs.shape[0]):
            m += body_start[obstacle_pairs[q, 0] + 1] - body_start[obstacle_pairs[q, 0]]
        for q in range(self_pairs.shape[0]):
            A, B = self_pairs[q, 0], self_pairs[q, 1]
            m += (body_start[A + 1] - body_start[A]) * (body_start[B + 1] - body_start[B])
        return m

    @njit(**compiled.IN_PLACE)
    def distance_rows(R, p, parent, axis, revolute, column, S, ball_joint, ball_centre, ball_radius, body_start, body_joint,
                      body_centre, body_radius, obstacle_pairs, kinds, params, self_pairs, limits, lag, hold, centres, bounds, grad,
                      nrm, G, h, which, dist, m, skip_from=0, skip_to=0):
        """The distance rows −(∂d/∂θ) S u ≤ d − margin from row m on, one per distance closer than the
        activation distance (limits = (margin, activation)): each ball of a body against an obstacle
        (:func:`pbdqp.geometry.distance.ball_to_obstacle`) and each pair of balls of two bodies,
        ∂d/∂θ = nᵀ(J_a − J_b) at the balls' centres (:func:`add_point_gradient`). R, p: the joint
        frames at θ; a pair whose bounding balls (body_joint, body_centre, body_radius: one ball about
        a body's balls) are farther apart than the activation distance is skipped (none of its
        balls could give a row); lag (n,) θ less the last command: with ``hold`` (a controller step) a
        row's bound is never below (∂d/∂θ)·lag (the last command held stays feasible:
        :meth:`pbdqp.qp.Collisions.inequalities`); centres (B, 3),
        grad (n,), nrm (3,), bounds (n_bodies, 3) work arrays; which (≥ rows, 2) int ← each row's pair
        (a ball and −1 − the obstacle, or two balls) and dist ← its distance d, metres (what
        :func:`arc_corrections` reads); the obstacle pairs skip_from ≤ q < skip_to give none (a held
        object's off the hand at this step, :func:`skipped_pairs`). Returns the row count."""
        if ball_joint.shape[0] == 0:
            return m
        points_on_joints(R, p, ball_joint, ball_centre, centres)
        points_on_joints(R, p, body_joint, body_centre, bounds)
        margin, activation = limits[0], limits[1]
        for q in range(obstacle_pairs.shape[0]):
            if skip_from <= q < skip_to:
                continue
            body, ob = obstacle_pairs[q, 0], obstacle_pairs[q, 1]
            if ball_to_obstacle(bounds[body, 0], bounds[body, 1], bounds[body, 2], body_radius[body], kinds[ob], params[ob], nrm) > activation:
                continue
            for b in range(body_start[body], body_start[body + 1]):
                d = ball_to_obstacle(centres[b, 0], centres[b, 1], centres[b, 2], ball_radius[b], kinds[ob], params[ob], nrm)
                if d > activation:
                    continue
                grad[:] = 0.0
                add_point_gradient(ball_joint[b], centres[b], nrm, 1.0, R, p, parent, axis, revolute, column, grad)
                write_distance_row(grad, S, lag, d - margin, hold, G, h, m)
                which[m, 0], which[m, 1], dist[m] = b, -1 - ob, d
                m += 1
        for q in range(self_pairs.shape[0]):
            A, B = self_pairs[q, 0], self_pairs[q, 1]
            dx = bounds[A, 0] - bounds[B, 0]
            dy = bounds[A, 1] - bounds[B, 1]
            dz = bounds[A, 2] - bounds[B, 2]
            if np.sqrt(dx * dx + dy * dy + dz * dz) - body_radius[A] - body_radius[B] > activation:
                continue
            for ia in range(body_start[A], body_start[A + 1]):
                for ib in range(body_start[B], body_start[B + 1]):
                    d = ball_to_ball(centres[ia, 0], centres[ia, 1], centres[ia, 2], ball_radius[ia],
                                     centres[ib, 0], centres[ib, 1], centres[ib, 2], ball_radius[ib], nrm)
                    if d > activation:
                        continue
                    grad[:] = 0.0
                    add_point_gradient(ball_joint[ia], centres[ia], nrm, 1.0, R, p, parent, axis, revolute, column, grad)
                    add_point_gradient(ball_joint[ib], centres[ib], nrm, -1.0, R, p, parent, axis, revolute, column, grad)
                    write_distance_row(grad, S, lag, d - margin, hold, G, h, m)
                    which[m, 0], which[m, 1], dist[m] = ia, ib, d
                    m += 1
        return m

    @njit(cache=True, error_model="numpy")
    def ball_clearances(thetas, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                        hand_rotation, held, reference, length, shortcut, ball_joint, ball_centre, ball_radius, body_start,
                        obstacle_pairs, kinds, params, self_pairs, out):
        """out (N, n_pairs) ← each pair's least ball distance at each θ of thetas (N, n_joints),
        metres (negative: the depth of penetration); the obstacle pairs first, then the self pairs
        (the order of :meth:`pbdqp.qp.Collisions.pair_names`). The tree's arrays as
        :meth:`pbdqp.kinematics.tree.KinematicTree.arrays` gives them; the balls' as
        :meth:`pbdqp.qp.Collisions.distance_model`."""
        n_tree, nx, nj = parent.shape[0], 3 * hand_joint.shape[0] + 3 * held.shape[0], thetas.shape[1]
        R, p = np.empty((n_tree, 3, 3)), np.empty((n_tree, 3))
        x, J, M, Rj = np.empty(nx), np.empty((nx, nj)), np.empty((3, 3)), np.empty((3, 3))
        centres, nrm = np.empty((ball_joint.shape[0], 3)), np.empty(3)
        n_obstacle = obstacle_pairs.shape[0]
        for k in range(thetas.shape[0]):
            hand_kinematics(thetas[k], parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                            ancestors, hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj)
            points_on_joints(R, p, ball_joint, ball_centre, centres)
            for q in range(n_obstacle):
                body, ob = obstacle_pairs[q, 0], obstacle_pairs[q, 1]
                best = np.inf
                for b in range(body_start[body], body_start[body + 1]):
                    d = ball_to_obstacle(centres[b, 0], centres[b, 1], centres[b, 2], ball_radius[b], kinds[ob], params[ob], nrm)
                    best = min(best, d)
                out[k, q] = best
            for q in range(self_pairs.shape[0]):
                A, B = self_pairs[q, 0], self_pairs[q, 1]
                best = np.inf
                for ia in range(body_start[A], body_start[A + 1]):
                    for ib in range(body_start[B], body_start[B + 1]):
                        d = ball_to_ball(centres[ia, 0], centres[ia, 1], centres[ia, 2], ball_radius[ia],
                                         centres[ib, 0], centres[ib, 1], centres[ib, 2], ball_radius[ib], nrm)
                        best = min(best, d)
                out[k, n_obstacle + q] = best

    @njit(cache=True, error_model="numpy")
    def distance_gradients(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                           hand_rotation, held, reference, length, shortcut, ball_joint, ball_centre, ball_radius, body_start, body_joint,
                           body_centre, body_radius, obstacle_pairs, kinds, params, self_pairs, activation, g, d, which,
                           skip_from=0, skip_to=0):
        """g (m, n_joints) ← ∂d/∂θ and d (m,) ← d, metres, of every distance closer than
        ``activation`` at one θ (n_joints,): :func:`distance_rows` with S = I, no hold and no
        margin, in the order of :meth:`pbdqp.qp.Collisions.rows`; g and d hold at least
        :func:`distance_count` rows, which (≥ m, 2) int ← their pairs (:func:`distance_rows`); the obstacle
        pairs skip_from ≤ q < skip_to give none. Returns m."""
        n, n_tree = theta.shape[0], parent.shape[0]
        nx = 3 * hand_joint.shape[0] + 3 * held.shape[0]
        R, p = np.empty((n_tree, 3, 3)), np.empty((n_tree, 3))
        x, J, M, Rj = np.empty(nx), np.empty((nx, n)), np.empty((3, 3)), np.empty((3, 3))
        hand_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                        ancestors, hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj)
        limits = np.array([0.0, activation])
        m = distance_rows(R, p, parent, axis, revolute, column, np.eye(n), ball_joint, ball_centre, ball_radius, body_start,
                          body_joint, body_centre, body_radius, obstacle_pairs, kinds, params, self_pairs, limits, np.zeros(n),
                          False, np.empty((ball_joint.shape[0], 3)), np.empty((body_joint.shape[0], 3)), np.empty(n),
                          np.empty(3), g, d, which, np.empty(d.shape[0]), 0, skip_from, skip_to)
        for r in range(m):  # the rows are −(∂d/∂θ) u ≤ d
            for i in range(n):
                g[r, i] = -g[r, i]
        return m

    @njit(**compiled.IN_PLACE)
    def arc_corrections(th, u, S, tree, ball_joint, ball_centre, ball_radius, kinds, params, limits, which, dist, G, h, start,
                        stop, R, p, x, J, M, Rj, centres, nrm, theta_new):
        """The distance rows start … stop − 1 of G u ≤ h (:func:`distance_rows` wrote them at θ = th
        with ``which`` and ``dist``) tightened by what the step u (n_u,) missed. The rows are linear
        in u, and a joint turning carries a ball on an arc, so the distance reached can fall short of
        the rows' prediction d − G[i] u; at every step in contact the shortfall adds up (a ball held
        at its margin while the arm sweeps along the obstacle creeps in by ~0.5 mm a step). A row
        whose pair ends within the margin (limits[0] − limits[3]) and closer than it was gets its
        bound lowered by the shortfall (h[i] −= prediction − reached, and 1 µm), so that the step
        solved again keeps the margin (or goes no deeper) at the posture it reaches.
        ``tree``: the 15 arrays of :meth:`pbdqp.kinematics.tree.KinematicTree.arrays`; R, p, x, J,
        M, Rj, centres (B, 3), nrm (3,), theta_new (n,) work arrays (overwritten). A step whose rows
        predict every distance ``ARC_BAND`` or more beyond the margin is not checked (no
        kinematics). Returns the number of rows tightened."""
        nearest = np.inf  # the least distance the rows predict: far enough beyond the margin, no arc can bring it in
        for i in range(start, stop):
            predicted = dist[i]
            for k in range(u.shape[0]):
                predicted -= G[i, k] * u[k]
            nearest = min(nearest, predicted)
        if nearest >= limits[0] - limits[3] + ARC_BAND:
            return 0
        parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors, hand_rotation, held, \
            reference, length, shortcut = tree
        for i in range(th.shape[0]):
            s = th[i]
            for a in range(u.shape[0]):
                s += S[i, a] * u[a]
            theta_new[i] = s
        hand_kinematics(theta_new, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset,
                        ancestors, hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj)
        points_on_joints(R, p, ball_joint, ball_centre, centres)
        margin = limits[0] - limits[3]
        tightened = 0
        for i in range(start, stop):
            a, b = which[i, 0], which[i, 1]
            if b < 0:
                reached = ball_to_obstacle(centres[a, 0], centres[a, 1], centres[a, 2], ball_radius[a], kinds[-1 - b],
                                           params[-1 - b], nrm)
            else:
                reached = ball_to_ball(centres[a, 0], centres[a, 1], centres[a, 2], ball_radius[a],
                                       centres[b, 0], centres[b, 1], centres[b, 2], ball_radius[b], nrm)
            if reached >= margin or reached >= dist[i]:
                continue
            predicted = dist[i]
            for k in range(u.shape[0]):
                predicted -= G[i, k] * u[k]
            if predicted > reached:
                h[i] -= predicted - reached + 1e-6
                tightened += 1
        return tightened

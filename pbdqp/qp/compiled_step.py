"""The compiled task step (numba): frame tasks and tasks of constant form within box bounds.

One step of :func:`pbdqp.qp.task_step` with its tasks and constraints restricted to what compiles:
frame tasks (:class:`~pbdqp.qp.tasks.FrameTask`: a pose, e = log₆(T_t⁻¹ T), or a position,
e = p − p_t), the tasks of constant form (posture, joint coupling, velocity damping: their
:func:`~pbdqp.qp.lagrange.constant_terms`), and joint and velocity limits (per joint: a box on
the step u = Δθ). The step is the same QP: its normal equations P u = b,

    P = Σ_frames JₑᵀWJₑ + μ I + P₀,  b = Σ_frames JₑᵀW(−gain · e) + k₀ − K₀ θ,

with μ each frame's Levenberg–Marquardt term, solved with the box's rows by the compiled dual
active set (:func:`pbdqp.qp.solvers.active_set.solve`). Tested equal to the Python step.
"""

from __future__ import annotations

import numpy as np

from ..kinematics import compiled
from .lagrange import constant_terms
from .tasks import FrameTask, RelativeFrameTask

#: the kernel's status for a posture that is not finite (after the active set's codes)
NOT_FINITE = 4
#: the columns of a frame task's row in the spec: its target's homogeneous matrix (16), its weight
#: (36), gain, lm, kind and root (:func:`frame_terms`)
SPEC = 56
#: the length of a :class:`StepArrays` header: n, k, whether outside terms are added, the tree's nt, kt,
#: m, h, then the offsets of the spec, the terms, the outside terms and the buffer in ``data``, and of
#: the work indices in ``ints``
HEADER = 12

if compiled.available():
    from numba import njit

    from ..kinematics.compiled import IN_PLACE
    from ..kinematics.frames import frame_kinematics, jlog6, log6
    from .solvers.active_set import solve as active_set_solve

    @njit(**IN_PLACE)
    def frame_terms(theta, frames, spec, S, identity, P, b, work):
        """Add the frame tasks' terms to a step's normal equations P u = b (n_u unknowns, θ̇ = S u):
        P += Σ (JₑS)ᵀW(JₑS) + μ SᵀS, b += Σ (JₑS)ᵀW(−gain · e) at posture θ (module docstring).
        ``frames``: the frame tree's arrays (:meth:`pbdqp.Robot.frame_tree`, its "hands" the tasks'
        frames, then the relative tasks' roots); ``spec`` (k, 56) each task's target pose (its 4 × 4
        homogeneous matrix, row by row), weight W (36: the position block for a position), gain, lm,
        kind (0: a pose, 1: a position, 2: a pose relative to a root frame) and the root's row;
        ``identity``: S = I;
        ``work``: :func:`frame_work_size` floats."""
        (parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors, hand_rotation, held,
         reference, length, shortcut) = frames
        n, nu, k, nt, kt = theta.shape[0], P.shape[0], spec.shape[0], parent.shape[0], hand_joint.shape[0]  # kt ≥ k: the roots
        o = 0
        R = work[o:o + 9 * nt].reshape((nt, 3, 3))
        o += 9 * nt
        p = work[o:o + 3 * nt].reshape((nt, 3))
        o += 3 * nt
        x = work[o:o + 3 * kt]
        o += 3 * kt
        J = work[o:o + 3 * kt * n].reshape((3 * kt, n))
        o += 3 * kt * n
        M = work[o:o + 9].reshape((3, 3))
        o += 9
        Rj = work[o:o + 9].reshape((3, 3))
        o += 9
        Rf = work[o:o + 9 * kt].reshape((kt, 3, 3))
        o += 9 * kt
        Jl = work[o:o + 6 * kt * n].reshape((kt, 6, n))
        o += 6 * kt * n
        Je = work[o:o + 6 * n].reshape((6, n))
        o += 6 * n
        JeS = work[o:o + 6 * nu].reshape((6, nu))
        o += 6 * nu
        WJ = work[o:o + 6 * nu].reshape((6, nu))
        o += 6 * nu
        RE = work[o:o + 9].reshape((3, 3))
        o += 9
        pE = work[o:o + 3]
        o += 3
        e = work[o:o + 6]
        o += 6
        JL = work[o:o + 36].reshape((6, 6))
        o += 36
        C = work[o:o + 9].reshape((3, 3))
        o += 9
        Rc = work[o:o + 9].reshape((3, 3))
        o += 9
        pc = work[o:o + 3]
        o += 3
        Jc = work[o:o + 6 * n].reshape((6, n))
        o += 6 * n
        Ad = work[o:o + 36].reshape((6, 6))
        frame_kinematics(theta, parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors,
                         hand_rotation, held, reference, length, shortcut, R, p, x, J, M, Rj, Rf, Jl)
        for f in range(k):
            kind = spec[f, 54]
            if 0.5 < kind < 1.5:  # a position: e = p − p_t, its world rows
                m = 3
                for a in range(3):
                    e[a] = x[3 * f + a] - spec[f, 4 * a + 3]
                    for c in range(n):
                        Je[a, c] = J[3 * f + a, c]
            else:  # a pose: E = T_t⁻¹ T = (R_tᵀ R, R_tᵀ (p − p_t)), e = log₆ E, Jₑ = Jlog₆(E) J_local
                m = 6
                if kind > 1.5:  # a relative pose: T = T_r⁻¹ T_f, J_local = J_f − Ad(T⁻¹) J_r
                    r = int(spec[f, 55])
                    for a in range(3):
                        s = 0.0
                        for c in range(3):
                            s += Rf[r, c, a] * (x[3 * f + c] - x[3 * r + c])
                            t = 0.0
                            for q in range(3):
                                t += Rf[r, q, a] * Rf[f, q, c]
                            Rc[a, c] = t
                        pc[a] = s
                    # Ad(T⁻¹) = [[Rᵀ, [−Rᵀp]ₓ Rᵀ], [0, Rᵀ]] of T = (Rc, pc)
                    q0 = -(Rc[0, 0] * pc[0] + Rc[1, 0] * pc[1] + Rc[2, 0] * pc[2])
                    q1 = -(Rc[0, 1] * pc[0] + Rc[1, 1] * pc[1] + Rc[2, 1] * pc[2])
                    q2 = -(Rc[0, 2] * pc[0] + Rc[1, 2] * pc[1] + Rc[2, 2] * pc[2])
                    for a in range(6):
                        for c in range(6):
                            Ad[a, c] = 0.0
                    for a in range(3):
                        for c in range(3):
                            Ad[a, c] = Rc[c, a]
                            Ad[3 + a, 3 + c] = Rc[c, a]
                    for c in range(3):  # [q]ₓ Rᵀ: row a of [q]ₓ times column c of Rᵀ
                        Ad[0, 3 + c] = -q2 * Rc[c, 1] + q1 * Rc[c, 2]
                        Ad[1, 3 + c] = q2 * Rc[c, 0] - q0 * Rc[c, 2]
                        Ad[2, 3 + c] = -q1 * Rc[c, 0] + q0 * Rc[c, 1]
                    for a in range(6):
                        for c in range(n):
                            s = Jl[f, a, c]
                            for q in range(6):
                                s -= Ad[a, q] * Jl[r, q, c]
                            Jc[a, c] = s
                else:
                    for a in range(3):
                        pc[a] = x[3 * f + a]
                        for c in range(3):
                            Rc[a, c] = Rf[f, a, c]
                    for a in range(6):
                        for c in range(n):
                            Jc[a, c] = Jl[f, a, c]
                for a in range(3):
                    s = 0.0
                    for c in range(3):
                        s += spec[f, 4 * c + a] * (pc[c] - spec[f, 4 * c + 3])
                        t = 0.0
                        for q in range(3):
                            t += spec[f, 4 * q + a] * Rc[q, c]
                        RE[a, c] = t
                    pE[a] = s
                log6(RE, pE, e)
                jlog6(RE, pE, JL, C)
                for a in range(6):
                    for c in range(n):
                        s = 0.0
                        for q in range(6):
                            s += JL[a, q] * Jc[q, c]
                        Je[a, c] = s
            if identity:
                for a in range(m):
                    for c in range(nu):
                        JeS[a, c] = Je[a, c]
            else:
                for a in range(m):
                    for c in range(nu):
                        s = 0.0
                        for q in range(n):
                            s += Je[a, q] * S[q, c]
                        JeS[a, c] = s
            g = spec[f, 52]
            mu = 0.0
            for a in range(m):  # c = −g e; μ = lm cᵀWc; b += (JₑS)ᵀWc
                s = 0.0
                for q in range(m):
                    s += spec[f, 16 + 6 * a + q] * e[q]
                mu += e[a] * s
                for c in range(nu):
                    b[c] -= g * JeS[a, c] * s
            mu *= spec[f, 53] * g * g
            for a in range(m):  # W (JₑS), once
                for c in range(nu):
                    t = 0.0
                    for q in range(m):
                        t += spec[f, 16 + 6 * a + q] * JeS[q, c]
                    WJ[a, c] = t
            for c in range(nu):  # P += (JₑS)ᵀW(JₑS) + μ SᵀS
                for c2 in range(c, nu):
                    s = 0.0
                    for a in range(m):
                        s += JeS[a, c] * WJ[a, c2]
                    if mu != 0.0:
                        if identity:
                            s += mu if c == c2 else 0.0
                        else:
                            for q in range(n):
                                s += mu * S[q, c] * S[q, c2]
                    P[c, c2] += s
                    if c2 != c:
                        P[c2, c] += s

    @njit(**IN_PLACE)
    def tree_views(floats, ints, revolute, nt, kt, m, h):
        """The frame tree's 15 arrays (:meth:`pbdqp.kinematics.KinematicTree.arrays`) as views of the
        flat ``floats`` and ``ints`` of :func:`flat_tree` (a tree of nt joints, kt frames with
        ancestors (kt, m), h frames held in orientation) and its ``revolute`` (nt,) bool."""
        o = 0
        R_place = floats[o:o + 9 * nt].reshape((nt, 3, 3))
        o += 9 * nt
        t_place = floats[o:o + 3 * nt].reshape((nt, 3))
        o += 3 * nt
        axis = floats[o:o + 3 * nt].reshape((nt, 3))
        o += 3 * nt
        fixed = floats[o:o + nt]
        o += nt
        hand_offset = floats[o:o + 3 * kt].reshape((kt, 3))
        o += 3 * kt
        hand_rotation = floats[o:o + 9 * kt].reshape((kt, 3, 3))
        o += 9 * kt
        reference = floats[o:o + 9 * h].reshape((h, 3, 3))
        o += 9 * h
        length = floats[o:o + 1]
        i = 0
        parent = ints[i:i + nt]
        i += nt
        column = ints[i:i + nt]
        i += nt
        hand_joint = ints[i:i + kt]
        i += kt
        ancestors = ints[i:i + kt * m].reshape((kt, m))
        i += kt * m
        held = ints[i:i + h]
        i += h
        shortcut = ints[i:i + 3 * nt].reshape((nt, 3))
        return (parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors, hand_rotation, held,
                reference, length, shortcut)

    @njit(**IN_PLACE)
    def task_step_kernel(theta, data, ints, bools, dt, tol, max_iter):
        """The step u (n,) from θ (module docstring), written into the start of the buffer: the frame
        tasks' terms (:func:`frame_terms`), the constant tasks' P0, K0, k0, and (when the header says
        so) the terms of tasks evaluated outside, within the joint bounds and speeds over ``dt``
        seconds. ``data`` and ``ints``: a :class:`StepArrays`' (the tree, the spec, the terms, the
        buffer, and the header of their offsets; ``bools``: the active set's flags (2n), then the tree's
        ``revolute``; few arguments: a compiled call costs ~60 ns for each array it is given). Returns (status, iterations); NOT_FINITE
        when θ is not finite."""
        n = theta.shape[0]
        for a in range(n):
            if not np.isfinite(theta[a]):
                return NOT_FINITE, 0
        k, outside = ints[1], ints[2]
        active = bools[:2 * n]
        frames = tree_views(data, ints[HEADER:], bools[2 * n:], ints[3], ints[4], ints[5], ints[6])
        spec = data[ints[7]:ints[7] + k * SPEC].reshape((k, SPEC))
        terms = data[ints[8]:ints[8] + n * (2 * n + 4)].reshape((n, 2 * n + 4))
        extra = data[ints[9]:ints[9] + n * (n + 1)].reshape((n, n + 1))
        buffer = data[ints[10]:]
        idx = ints[ints[11]:ints[11] + n]
        o = 0
        u = buffer[o:o + n]
        o += n
        P = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        b = buffer[o:o + n]
        o += n
        negb = buffer[o:o + n]
        o += n
        G = buffer[o:o + 2 * n * n].reshape((2 * n, n))
        o += 2 * n * n
        h = buffer[o:o + 2 * n]
        o += 2 * n
        lam = buffer[o:o + 2 * n]
        o += 2 * n
        L = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        Y = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        S = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        Ls = buffer[o:o + n * n].reshape((n, n))
        o += n * n
        d = buffer[o:o + n]
        o += n
        r = buffer[o:o + n]
        o += n
        w = buffer[o:o + n]
        o += n
        tmp = buffer[o:o + n]
        o += n
        for a in range(n):  # P0 (+ the outside tasks' P), b = k0 − K0 θ (+ theirs)
            s = terms[a, 2 * n]
            for c in range(n):
                P[a, c] = terms[a, c]
                s -= terms[a, n + c] * theta[c]
            b[a] = s
            if outside:
                for c in range(n):
                    P[a, c] += extra[a, c]
                b[a] += extra[a, n]
        if k > 0:
            frame_terms(theta, frames, spec, S, True, P, b, buffer[o:])  # S unused (the identity), a work array here
        rows = 0
        for a in range(n):  # the box: max(lo − θ, −v dt) ≤ u ≤ min(hi − θ, v dt)
            speed = terms[a, 2 * n + 3] * dt
            upper = min(terms[a, 2 * n + 2] - theta[a], speed)
            lower = max(terms[a, 2 * n + 1] - theta[a], -speed)
            if upper < np.inf:
                for c in range(n):
                    G[rows, c] = 0.0
                G[rows, a] = 1.0
                h[rows] = upper
                rows += 1
            if lower > -np.inf:
                for c in range(n):
                    G[rows, c] = 0.0
                G[rows, a] = -1.0
                h[rows] = -lower
                rows += 1
        for a in range(n):
            negb[a] = -b[a]
        return active_set_solve(P, negb, G[:rows], h[:rows], u, lam[:rows], active[:rows], L, Y, S, Ls, d, r, w, tmp, idx, tol,
                                max_iter, False)


def frame_work_size(n: int, n_u: int, n_tree: int, k: int) -> int:
    """Floats in :func:`frame_terms`'s work array: n joints, n_u unknowns, a frame tree of n_tree joints
    and k frames (its "hands": the tasks' frames and the relative tasks' roots)."""
    return 12 * n_tree + 3 * k + 3 * k * n + 18 + 9 * k + 6 * k * n + 6 * n + 12 * n_u + 63 + 48 + 6 * n


if compiled.available():  # the rollout sizes its frames' work array inside the kernel
    frame_work_size = njit(cache=True)(frame_work_size)


def buffer_size(n: int, n_tree: int, k: int) -> int:
    """Floats in :func:`task_step_kernel`'s work buffer for n joints, a tree of n_tree joints and k frames."""
    return 7 * n * n + 11 * n + frame_work_size(n, n, n_tree, k)  # u, P, b, −b, G, h, λ, the active set's


def flat_tree(arrays) -> tuple:
    """(floats, ints, revolute, (nt, kt, m, h)): the frame tree's arrays (:meth:`pbdqp.kinematics.KinematicTree.arrays`)
    laid end to end in the order :func:`tree_views` reads them back."""
    (parent, R_place, t_place, axis, revolute, column, fixed, hand_joint, hand_offset, ancestors, hand_rotation, held,
     reference, length, shortcut) = arrays
    floats = np.concatenate([R_place.ravel(), t_place.ravel(), axis.ravel(), fixed, hand_offset.ravel(), hand_rotation.ravel(),
                             reference.ravel(), length])
    ints = np.concatenate([parent, column, hand_joint, ancestors.ravel(), held, shortcut.ravel()])
    return floats, ints.astype(np.int64), revolute, (len(parent), len(hand_joint), ancestors.shape[1], len(held))


class StepArrays:
    """Everything :func:`task_step_kernel` reads and writes, in two flat arrays: ``data`` (floats: the
    frame tree, ``spec`` (k, :data:`SPEC`), ``terms`` (n, 2n + 4), ``outside`` (n, n + 1), the work
    buffer), ``ints`` (the header, the tree's integers, the work indices) and ``bools`` (the active
    set's flags, the tree's revolute joints); ``spec``, ``terms``,
    ``outside`` and ``u`` are views into ``data``.

    ``terms``: P0 (n columns), K0 (n), k0, then the joint bounds lo, hi (radians) and speeds
    (rad/s; ±inf: none). ``outside``: the normal equations' terms (P, b) of tasks evaluated outside
    the kernel, added to the step when :meth:`add_outside` is on.
    """

    def __init__(self, tree_arrays, n: int, k: int):
        floats, tree_ints, revolute, (nt, kt, m, h) = flat_tree(tree_arrays)
        sizes = [len(floats), k * SPEC, n * (2 * n + 4), n * (n + 1), buffer_size(n, nt, kt)]
        offsets = np.cumsum([0] + sizes)
        self.data = np.zeros(offsets[-1])
        self.data[:len(floats)] = floats
        header = [n, k, 0, nt, kt, m, h, *offsets[1:5], HEADER + len(tree_ints)]
        self.ints = np.concatenate([np.array(header, dtype=np.int64), tree_ints, np.zeros(n, dtype=np.int64)])
        self.spec = self.data[offsets[1]:offsets[2]].reshape(k, SPEC)
        self.terms = self.data[offsets[2]:offsets[3]].reshape(n, 2 * n + 4)
        self.outside = self.data[offsets[3]:offsets[4]].reshape(n, n + 1)
        self.u = self.data[offsets[4]:offsets[4] + n]
        self.bools = np.concatenate([np.zeros(2 * n, dtype=np.bool_), revolute])

    def add_outside(self, on: bool) -> None:
        """Whether the step adds :attr:`outside`'s terms."""
        self.ints[2] = int(on)


#: the frame tree and spec of no frame task (the compiled rollout's default: :func:`frame_terms` not called)
NO_FRAMES = ((np.zeros(0, dtype=np.int64), np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.bool_),
              np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 3)),
              np.zeros((0, 1), dtype=np.int64), np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64), np.zeros((0, 3, 3)), np.zeros(1),
              np.zeros((0, 3), dtype=np.int64)), np.zeros((0, SPEC)))


def pack_frames(tasks, spec, poses, W_rows, versions) -> None:
    """Write frame tasks' (:class:`~pbdqp.qp.tasks.FrameTask`, :class:`~pbdqp.qp.tasks.RelativeFrameTask`)
    targets, weights, gains, lm, kinds and roots into the rows of ``spec`` (k, :data:`SPEC`) (poses,
    W_rows: lists of its rows' views (4, 4), (6, 6): :func:`spec_views`). The targets are read every time (a pose may have been
    changed in place); the rest when a task's ``version`` is not the one in ``versions`` (k,), a list
    updated here (-1: never written). The relative tasks' roots are the frame tree's rows after the
    tasks' own (:func:`tree_frames`)."""
    roots = len(tasks)
    for f, task in enumerate(tasks):
        target = task.target
        if target is None:
            raise ValueError(f"{type(task).__name__}({task.frame!r}) has no target: call set_target() first")
        poses[f][...] = target.homogeneous  # one read and one write (the rotation and the position apart: twice each)
        relative = type(task) is RelativeFrameTask
        if task.version != versions[f]:
            versions[f] = task.version
            position = getattr(task, "position_only", False)
            size = 3 if position else 6
            W_rows[f][...] = 0.0
            W_rows[f][:size, :size] = task.weight(size)
            spec[f, 52:56] = (task.gain, task.lm_damping) + ((2.0, float(roots)) if relative else (float(position), 0.0))
        roots += relative


def tree_frames(robot, tasks) -> list:
    """The frame ids of a frame tree for ``tasks``: each task's frame, then each relative task's root."""
    return [robot.frame_id(t.frame) for t in tasks] + [robot.frame_id(t.root) for t in tasks if type(t) is RelativeFrameTask]


def spec_views(spec) -> tuple:
    """(poses, W): lists of each row's views (4, 4) and (6, 6) of a frame spec's columns."""
    return [row[:16].reshape(4, 4) for row in spec], [row[16:52].reshape(6, 6) for row in spec]


def frame_arrays(robot, tasks) -> tuple:
    """(the frame tree's arrays, spec (k, :data:`SPEC`)) of frame tasks ``tasks`` on ``robot``, their targets
    read now (:func:`frame_terms`)."""
    tree = robot.frame_tree(tree_frames(robot, tasks))
    spec = np.zeros((len(tasks), SPEC))
    pack_frames(tasks, spec, *spec_views(spec), [-1] * len(tasks))
    return tree.arrays(), spec


#: the frame tasks the compiled steps hold
FRAME_KINDS = (FrameTask, RelativeFrameTask)


def split_frames(tasks) -> tuple:
    """(the frame tasks of :data:`FRAME_KINDS`, the others), each in the order given."""
    return [t for t in tasks if type(t) in FRAME_KINDS], [t for t in tasks if type(t) not in FRAME_KINDS]


def compiled_extras(tasks, robot, space):
    """(terms, frames) of extra tasks that the compiled rollout runs beside the learned ones: the
    constant-form tasks' :func:`~pbdqp.qp.lagrange.constant_terms` (or None without any), and the
    frame tasks' :func:`frame_arrays` (a pose, a position, a relative pose; or None without any);
    None when one task is none of these (a task of one's own: the Python step)."""
    frames, others = split_frames(tasks)
    terms = constant_terms(others, robot, space) if others else None
    if others and terms is None:
        return None
    return terms, (frame_arrays(robot, frames) if frames else None)

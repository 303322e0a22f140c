"""Distance constraints: the robot keeps a margin from obstacles and from itself.

For every pair (a robot body and an obstacle, or two robot bodies) closer than ``activation``, the
step's row d + (∂d/∂θ) S u ≥ margin, with d and the witness points from coal and
∂d/∂θ = nᵀ(J_a − J_b) (:mod:`pbdqp.kinematics.collision`). The bodies are the balls fitted to the
URDF's collision geometry (``geometry="spheres"``, the default: they contain the meshes, so the
margin they keep is kept by the meshes too; this is what the compiled controller runs) or the
collision meshes themselves (``"meshes"``: exact, Python path only).
"""

from __future__ import annotations

import numpy as np

from ..geometry.held import HeldObject
from ..geometry.shapes import Obstacle
from ..kinematics import clearance, sliding
from ..kinematics.collision import distance
from ..kinematics.compiled import kernel_array
from .constraints import Constraint

GEOMETRIES = ("spheres", "meshes")


class Collisions(Constraint):
    """Keep ``margin`` metres between the robot and the obstacles (and between its own bodies).

    Parameters
    ----------
    robot : Robot whose collision model (:attr:`Robot.collision`) is used
    obstacles : sequence of :class:`pbdqp.geometry.Obstacle` (boxes, spheres, capsules, planes)
    margin : float ≥ 0, metres kept clear
    self_collision : bool, also keep the margin between the robot's own bodies: every pair that
        some joint of θ moves relative to each other, except adjacent links (one joint apart), pairs
        whose fitted balls already touch at the robot's rest posture or at any of ``postures`` (the
        balls of neighbouring links that overlap there: a motion known to be free of collisions,
        such as the demonstrations, shows the overlap is the model's, not the robot's), pairs an
        SRDF's ``<disable_collisions>`` names (``srdf``) and pairs in ``ignore``
    geometry : "spheres" (default: the fitted balls; compiled) or "meshes" (the URDF's shapes; Python path)
    activation : float > margin, metres: pairs farther apart give no row at a step
    allowance : float ≥ 0, metres the rows keep beyond ``margin`` (default 1 mm): the rows are
        linear in the step, and a joint turning carries a point on an arc, not along its tangent,
        so the distance reached falls short of the rows' prediction (by 0.35 mm at most on the
        Panda's wall task at its speed limits, 0.1 rad per step); the allowance keeps the margin
    ignore : sequence of (link, link) pairs (names of URDF links or collision geometries) left out
    srdf : path of an SRDF file whose ``<disable_collisions>`` pairs are left out
    postures : (N, n_joints) radians, postures known to be free of collisions (see ``self_collision``)
    slide : bool (default False), the greedy step and the Controller slide along an obstacle that
        holds the task's motion back instead of stopping at it: a push of the blocked ball along
        the obstacle's surface, the way round, added to the step's cost
        (:mod:`pbdqp.kinematics.sliding`; the rows, so the margin, unchanged). Local: a concave
        trap or two obstacles pushing against each other still stop the arm (``blocked``). The
        fitted balls only (``geometry="spheres"``); the whole-horizon optimiser ignores it
    gain : float in (0, 1], a control-barrier gain γ (default 1: the hard rows): with γ < 1 a step
        may take only γ of the distance left above the margin, d(θ_j) − margin ≥ (1 − γ)(d(θ_{j−1})
        − margin) (linearised), so the arm slows as it nears an obstacle; a barrier runs on the
        Python path (the compiled rows are the hard ones)
    held : a :class:`pbdqp.geometry.held.HeldObject`, or None: the object a hand carries, part of
        the robot while held (its window of skill steps; every step without one): its fitted balls
        keep the margin from the obstacles as the arm's do (not from the arm: the hand holds it).
        Its rows run compiled (the rollout leaves them out off its window) and on the Python path;
        :meth:`held_clearances` measures it

    Raises
    ------
    ValueError
        No obstacle and no self-collision, an unknown geometry, a margin or activation out of range,
        an obstacle that is not an Obstacle, an unknown link in ``ignore``, or a robot without
        collision geometry.
    """

    def __init__(self, robot, obstacles=(), margin: float = 0.01, self_collision: bool = False, geometry: str = "spheres",
                 activation: float = 0.1, ignore=(), srdf=None, postures=None, allowance: float = 0.001, slide: bool = False,
                 gain: float = 1.0, held=None):
        obstacles = list(obstacles or ())
        bad = [o for o in obstacles if not isinstance(o, Obstacle)]
        if bad:
            raise ValueError(f"obstacles must be pbdqp.geometry obstacles (Box, Sphere, Capsule, Plane), got {bad[0]!r}")
        if geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
        if not (isinstance(self_collision, (bool, np.bool_))):
            raise TypeError(f"self_collision must be True or False, got {self_collision!r}")
        margin, activation, allowance = float(margin), float(activation), float(allowance)
        if not margin >= 0:
            raise ValueError(f"margin must be ≥ 0 metres, got {margin}")
        if not allowance >= 0:
            raise ValueError(f"allowance must be ≥ 0 metres, got {allowance}")
        if not activation > margin:
            raise ValueError(f"activation ({activation} m) must exceed the margin ({margin} m)")
        if not obstacles and not self_collision:
            raise ValueError("Collisions needs obstacles or self_collision=True")
        if not (isinstance(slide, (bool, np.bool_))):
            raise TypeError(f"slide must be True or False, got {slide!r}")
        if slide and geometry != "spheres":
            raise ValueError("slide=True needs geometry='spheres' (the sliding step is compiled on the fitted balls)")
        if slide and not obstacles:
            raise ValueError("slide=True needs obstacles to slide along")
        self.gain = float(gain)
        if not 0 < self.gain <= 1:
            raise ValueError(f"Collisions: the barrier gain must lie in (0, 1], got {gain}")
        self.slide = bool(slide)
        self.robot, self.obstacles, self.margin, self.activation, self.allowance = robot, obstacles, margin, activation, allowance
        self.geometry, self.self_collision = geometry, bool(self_collision)
        if held is not None and not isinstance(held, HeldObject):
            raise ValueError(f"held must be a pbdqp.geometry.HeldObject, got {held!r}")
        if held is not None and not obstacles:
            raise ValueError("a held object keeps its margin from obstacles: give some")
        self.held = held
        model = robot.collision if held is None else robot.collision.with_held(held)
        self.model = model
        arm = len(robot.collision.bodies)  # the robot's own bodies; a held object's body after them
        moving = [i for i, b in enumerate(model.bodies[:arm]) if b.columns]
        self.obstacle_pairs = [(i, k) for i in moving for k in range(len(obstacles))]
        self.held_pairs = [(arm, k) for k in range(len(obstacles))] if held is not None else []
        self.self_pairs = []
        if self.self_collision:
            left_out = set()
            for a_name, b_name in ignore:
                left_out |= {tuple(sorted((a, b))) for a in model.index(a_name) for b in model.index(b_name)}
            if srdf is not None:
                left_out |= model.srdf_pairs(srdf)
            free = [robot.rest] + ([] if postures is None else list(np.asarray(postures, float).reshape(-1, robot.n_joints)))
            candidates = [p for p in model.moving_pairs() if p not in left_out and p[1] < arm]
            touching = set()
            for theta in free:
                R, p, _ = robot.joint_frames(theta)
                centres = model.ball_centres(R, p)
                for a, b in candidates:
                    if self.ball_distance(centres, a, b) <= 0.0:
                        touching.add((a, b))
            self.self_pairs = [p for p in candidates if p not in touching]
            self.left_out = sorted(left_out | touching)
        else:
            self.left_out = []
        parts = ([f"{len(obstacles)} obstacle(s)"] if obstacles else []) + (["self"] if self.self_collision else []) + \
            (["sliding"] if self.slide else []) + ([held.name] if held is not None else [])
        self.name = f"Collisions({', '.join(parts)}, margin {margin:g} m, {geometry})"

    def ball_distance(self, centres, a: int, b: int) -> float:
        """The smallest distance between the balls of bodies a and b (centres (B, 3) in the world)."""
        m = self.model
        ca, ra = centres[m.body_start[a]:m.body_start[a + 1]], m.ball_radius[m.body_start[a]:m.body_start[a + 1]]
        cb, rb = centres[m.body_start[b]:m.body_start[b + 1]], m.ball_radius[m.body_start[b]:m.body_start[b + 1]]
        return float((np.sqrt(((ca[:, None] - cb[None]) ** 2).sum(axis=2)) - ra[:, None] - rb[None]).min())

    def pair_names(self, held: bool = False) -> list[str]:
        """A name per pair, obstacle pairs first (with ``held``, the held object's after the arm's),
        then self pairs (the order of :meth:`clearances`)."""
        bodies = self.model.bodies
        return ([f"{bodies[i].name} – {self.obstacles[k].name}" for i, k in self.obstacle_pairs + (self.held_pairs if held else [])] +
                [f"{bodies[a].name} – {bodies[b].name}" for a, b in self.self_pairs])

    def witnesses(self, theta, geometry: str | None = None, jacobian: bool = False, held: bool = False):
        """The distances at θ (n_joints,) by coal, per pair (:meth:`pair_names`; with ``held`` the
        held object's obstacle pairs after the arm's) a list of (d, w_a, w_b, n)
        (:func:`pbdqp.kinematics.collision.distance`): with ``"spheres"`` one per
        ball (against an obstacle) or per pair of balls (two bodies), with ``"meshes"`` one (the held
        object: its own shape); and the joint frames (R, p, J)."""
        geometry = self.geometry if geometry is None else geometry
        if geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
        R, p, J = self.robot.joint_frames(theta, jacobian)
        centres = self.model.ball_centres(R, p) if geometry == "spheres" else None  # every ball once
        shapes = {}

        def of(body):
            if body not in shapes:
                shapes[body] = self.model.shapes(R, p, body, centres)
            return shapes[body]

        placed = [o.coal() for o in self.obstacles]
        out = [[distance(s, placed[k]) for s in of(i)] for i, k in self.obstacle_pairs + (self.held_pairs if held else [])]
        out += [[distance(s, t) for s in of(a) for t in of(b)] for a, b in self.self_pairs]
        return out, (R, p, J)

    def clearances(self, theta, geometry: str | None = None, compiled: bool = True, held: bool = False) -> np.ndarray:
        """(n_pairs,) or (N, n_pairs) the pairs' distances in metres at θ (n_joints,) or (N, n_joints)
        (negative: penetration depth): with the constraint's geometry, or ``geometry="meshes"`` for
        the URDF's exact shapes by coal (a held object's own shape). The fitted balls' distances
        are the compiled closed forms (:func:`pbdqp.kinematics.clearance.ball_clearances`, ~10 µs a
        posture) unless ``compiled=False``, which asks coal for the same balls (~4 ms a posture).
        With ``held`` the held object's pairs too, as if it were on the hand at every θ
        (:meth:`pair_names` ``(held=True)``: pick the steps it is held)."""
        held = held and self.held is not None
        geometry = self.geometry if geometry is None else geometry
        if geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
        theta = np.asarray(theta, float)
        if geometry == "spheres" and compiled and clearance.compiled.available():
            thetas = kernel_array(theta.reshape(-1, self.robot.n_joints))
            tree, model = self._kernel_arrays(held)  # model: ball_joint, ball_centre, ball_radius, body_start, …
            out = np.empty((len(thetas), len(model[7]) + len(self.self_pairs)))
            clearance.ball_clearances(thetas, *tree, *model[:4], *model[7:11], out)
            return out if theta.ndim == 2 else out[0]
        if theta.ndim == 2:
            return np.array([self.clearances(t, geometry, compiled, held) for t in theta]).reshape(len(theta), -1)
        return np.array([min(w[0] for w in pair) for pair in self.witnesses(theta, geometry, held=held)[0]])

    def clearances_along(self, theta, phase) -> np.ndarray:
        """(N, n_pairs) :meth:`clearances` of postures θ (N, n_joints) of a motion aimed at the phases
        ``phase`` (N,) (skill steps): with a held object, its pairs too (:meth:`pair_names`
        ``(held=True)``), inf at the postures it is not held at (:meth:`HeldObject.held_along`)."""
        if self.held is None:
            return self.clearances(theta)
        clear = self.clearances(theta, held=True)
        a = len(self.obstacle_pairs)
        clear[~self.held.held_along(phase), a:a + len(self.held_pairs)] = np.inf  # off the hand: not its clearance
        return clear

    def held_clearances(self, theta, geometry: str = "meshes") -> np.ndarray:
        """(n_obstacles,) or (N, n_obstacles) the held object's distance to each obstacle, metres, at
        θ (n_joints,) or (N, n_joints), were it on the hand (pick the held steps: its ``window``), by
        coal: on its own shape (``"meshes"``, default) or its fitted balls (``"spheres"``)."""
        if self.held is None:
            raise ValueError(f"{self.name} has no held object")
        a = len(self.obstacle_pairs)
        out = self.clearances(theta, geometry, held=True)
        return out[..., a:a + len(self.held_pairs)]

    def _kernel_arrays(self, held: bool = False) -> tuple:
        """(tree, model): the robot's tree (:meth:`pbdqp.kinematics.tree.KinematicTree.arrays`) and the
        12 arrays of the balls and pairs of :meth:`distance_model` (with ``held``, the held object's
        obstacle pairs too), as the compiled passes take them (made once; the model's entries are
        named by their place in :meth:`distance_model`)."""
        key = "_kernel_held" if held else "_kernel"
        if key not in self.__dict__:
            self.__dict__[key] = (self.robot.tree.arrays(), tuple(kernel_array(a) for a in self.ball_arrays(self.robot, held)))
        return self.__dict__[key]

    def rows(self, theta, compiled: bool = True, held: bool = False):
        """(g (m, n_joints), d (m,)): ∂d/∂θ and d of every distance closer than ``activation`` at θ
        (each ball, or each pair of balls, with ``"spheres"``; each pair of bodies with ``"meshes"``;
        with ``held``, the held object's too). The fitted balls' rows are the compiled closed forms
        (:func:`pbdqp.kinematics.clearance.distance_gradients`) unless ``compiled=False``, which
        asks coal for the witness points of the same balls."""
        held = held and self.held is not None
        if self.geometry == "spheres" and compiled and clearance.compiled.available():
            tree, model = self._kernel_arrays(held)
            theta = kernel_array(np.asarray(theta, float).reshape(self.robot.n_joints))
            m_max = clearance.distance_count(model[3], model[7], model[10])  # body_start, obstacle_pairs, self_pairs
            g, d = np.empty((m_max, self.robot.n_joints)), np.empty(m_max)
            m = clearance.distance_gradients(theta, *tree, *model[:11], self.activation, g, d, np.empty((m_max, 2), dtype=np.int64))
            return g[:m], d[:m]
        found, (R, p, J) = self.witnesses(theta, jacobian=True, held=held)
        bodies = self.model.bodies
        pairs = self.obstacle_pairs + (self.held_pairs if held else [])
        joints = [(bodies[i].joint, None) for i, _ in pairs] + [(bodies[a].joint, bodies[b].joint) for a, b in self.self_pairs]
        g, d = [], []
        for pair, (ja, jb) in zip(found, joints):
            for dist, wa, wb, n in pair:
                if dist > self.activation:
                    continue
                Ja = self.model.point_jacobian(R, p, J, ja, wa)
                Jb = 0.0 if jb is None else self.model.point_jacobian(R, p, J, jb, wb)
                g.append(n @ (Ja - Jb))
                d.append(dist)
        return np.array(g).reshape(-1, self.robot.n_joints), np.array(d)

    def distance_model(self, robot):
        """The arrays of the compiled distance rows (:func:`pbdqp.kinematics.clearance.distance_rows`)
        with the fitted balls (:meth:`ball_arrays`), or None with ``geometry="meshes"`` or a barrier
        gain below 1 (Python path)."""
        if self.geometry != "spheres" or self.gain != 1:
            return None
        return self.ball_arrays(robot, held=self.held is not None)

    def ball_arrays(self, robot, held: bool = False):
        """The arrays of :func:`pbdqp.kinematics.clearance.distance_rows` for the fitted balls (with
        ``held``, the held object's obstacle pairs after the arm's)."""
        if robot is not self.robot and robot.identity() != self.robot.identity():
            raise ValueError(f"{self.name} was made for {self.robot!r}, not {robot!r}")
        m = self.model
        kinds = np.array([o.kind for o in self.obstacles], dtype=np.int64)
        params = np.array([o.params for o in self.obstacles], dtype=float).reshape(-1, 15)
        return (m.ball_joint, m.ball_centre, m.ball_radius, m.body_start, m.body_joint, m.body_centre, m.body_radius,
                np.array(self.obstacle_pairs + (self.held_pairs if held else []), dtype=np.int64).reshape(-1, 2), kinds, params,
                np.array(self.self_pairs, dtype=np.int64).reshape(-1, 2),
                np.array([self.margin + self.allowance, self.activation, sliding.WEIGHT if self.slide else 0.0, self.allowance] +
                         (self.held_limits() if held else [])))

    def held_limits(self) -> list:
        """[the held object's body, its first held step, its stop step] (floats; −1 and ±inf without
        a window: held at every step): what the compiled rollout reads after the four limits of
        :meth:`ball_arrays` to leave its rows out at the steps it is not held (the aimed step
        rounded, as :meth:`inequalities` reads ``state.skill_step``)."""
        first, stop = self.held.window if self.held.window is not None else (-np.inf, np.inf)
        return [float(self.held_pairs[0][0]), float(first), float(stop)]

    def pushes(self, theta, S, u_star, u, P, q) -> int:
        """The sliding step's pushes (:func:`pbdqp.kinematics.sliding.add_pushes`, the compiled
        rollout's own) added to the step cost ½uᵀPu − qᵀu at θ (n_joints,): P (n_u, n_u) and q
        (n_u,) changed in place; u_star and u (n_u,) the unconstrained and the constrained step in
        the decision space S (n_joints, n_u). Returns how many were added (0 without ``slide``)."""
        if not self.slide:
            return 0
        tree, model = self._kernel_arrays()
        theta = kernel_array(np.asarray(theta, float).reshape(self.robot.n_joints))
        return sliding.pushes_at(theta, *tree, *model, kernel_array(S, float), kernel_array(u_star, float), kernel_array(u, float), P, q)

    def inequalities(self, state):
        """−(∂d/∂θ) S u ≤ γ (d − margin − allowance) for each distance under ``activation`` at θ_{j−1}
        (γ the barrier gain, 1 by default).

        In a controller step (``state.hold``) the bound is max(d − margin − allowance,
        (∂d/∂θ)·lag): a posture already within the margin (a start there, a measured posture that
        lagged its command into it) may hold the last command and may not go deeper, so the step
        stays feasible; the whole-horizon optimiser asks for the strict rows. A held object's rows
        join at the steps it is held (``held.held_at(state.skill_step)``)."""
        g, d = self.rows(state.theta, held=self.held is not None and self.held.held_at(state.skill_step))
        if not len(d):
            return None
        h = self.gain * (d - self.margin - self.allowance)
        if state.hold:
            h = np.maximum(h, g @ state.lag)
        return -g @ state.S, h

    def arc_corrected(self, theta, S, u, G, h) -> int:
        """The rows of this constraint in a step at θ (n_joints,), G (m, n_u) u ≤ h (m,) as
        :meth:`inequalities` gave them, tightened in place by what the step u (n_u,) missed on the
        balls' arcs (:func:`pbdqp.kinematics.clearance.arc_corrections`, the compiled rollout's
        own). Returns how many rows were tightened (0 with ``geometry="meshes"``: coal's rows)."""
        if self.geometry != "spheres" or not len(h):
            return 0
        n = self.robot.n_joints
        theta = kernel_array(np.asarray(theta, float).reshape(n))
        for held in ((False, True) if self.held is not None else (False,)):  # the rows given: with the held object's or not
            tree, model = self._kernel_arrays(held)
            m_max = clearance.distance_count(model[3], model[7], model[10])  # body_start, obstacle_pairs, self_pairs
            g, d, which = np.empty((m_max, n)), np.empty(m_max), np.empty((m_max, 2), dtype=np.int64)
            m = clearance.distance_gradients(theta, *tree, *model[:11], self.activation, g, d, which)
            if m == len(h):
                break
        if m != len(h):
            raise ValueError(f"{self.name}: {len(h)} rows given for the {m} this posture has")
        n_tree, nx = len(tree[0]), self.robot.n_x
        return clearance.arc_corrections(theta, kernel_array(u, float), kernel_array(S, float), tree, model[0], model[1],
                                         model[2], model[8], model[9], model[11], which, d, G, h, 0, m,
                                         np.empty((n_tree, 3, 3)), np.empty((n_tree, 3)), np.empty(nx), np.empty((nx, n)),
                                         np.empty((3, 3)), np.empty((3, 3)), np.empty((len(model[0]), 3)), np.empty(3), np.empty(n))

"""Distance constraints: the robot keeps a margin from obstacles and from itself.

For every pair (a robot body and an obstacle, or two robot bodies) closer than ``activation``, the
step's row d + (∂d/∂θ) S u ≥ margin, with d and the witness points from coal and
∂d/∂θ = nᵀ(J_a − J_b) (:mod:`pbdqp.kinematics.collision`). The bodies are the balls fitted to the
URDF's collision geometry (``geometry="spheres"``, the default: they contain the meshes, so the
margin they keep is kept by the meshes too; this is what the compiled controller runs) or the
collision meshes themselves (``"meshes"``: exact, Python path only).
"""

from __future__ import annotations

import copy

import numpy as np

from ..geometry.held import HeldObject
from ..geometry.shapes import Obstacle
from ..kinematics import clearance, sliding
from ..kinematics.collision import distance
from ..kinematics.compiled import kernel_array
from ..util.checks import finite_array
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
    put_down : an obstacle (:meth:`HeldObject.put_down_at`: the held object where its hand let go of
        it; :meth:`put_down` makes it from a motion), or None: from the held object's ``window``'s
        stop on (its release) the arm keeps the margin from it, all but the bodies of the hand that
        held it (they touched it there: MoveIt's touch links); needs ``held`` with a window

    Raises
    ------
    ValueError
        No obstacle and no self-collision, an unknown geometry, a margin or activation out of range,
        an obstacle that is not an Obstacle, an unknown link in ``ignore``, or a robot without
        collision geometry.
    """

    def __init__(self, robot, obstacles=(), margin: float = 0.01, self_collision: bool = False, geometry: str = "spheres",
                 activation: float = 0.1, ignore=(), srdf=None, postures=None, allowance: float = 0.001, slide: bool = False,
                 gain: float = 1.0, held=None, put_down=None):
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
        if put_down is not None and (held is None or held.window is None or not isinstance(put_down, Obstacle)):
            raise ValueError("put_down is an obstacle (HeldObject.put_down_at) where a held object with a window was let go of: "
                             f"give held=HeldObject(..., window=...); got held={held!r}, put_down={put_down!r}")
        self.held = held
        model = robot.collision if held is None else robot.collision.with_held(held)
        self.model = model
        arm = len(robot.collision.bodies)  # the robot's own bodies; a held object's body after them
        self.moving = moving = [i for i, b in enumerate(model.bodies[:arm]) if b.columns]  # the arm's bodies that move
        self.obstacle_pairs = [(i, k) for i in moving for k in range(len(obstacles))]
        self.held_pairs = [(arm, k) for k in range(len(obstacles))] if held is not None else []
        self._put(put_down)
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
        self.name = self._named()

    def _named(self) -> str:
        """"Collisions(2 obstacle(s), self, held box, margin 0.01 m, spheres)": what it keeps clear."""
        parts = ([f"{len(self.obstacles)} obstacle(s)"] if self.obstacles else []) + (["self"] if self.self_collision else []) + \
            (["sliding"] if self.slide else []) + ([self.held.name] if self.held is not None else []) + \
            ([self.put_down_obstacle.name] if self.put_down_obstacle is not None else [])
        return f"Collisions({', '.join(parts)}, margin {self.margin:g} m, {self.geometry})"

    def ball_distance(self, centres, a: int, b: int) -> float:
        """The smallest distance between the balls of bodies a and b (centres (B, 3) in the world)."""
        m = self.model
        ca, ra = centres[m.body_start[a]:m.body_start[a + 1]], m.ball_radius[m.body_start[a]:m.body_start[a + 1]]
        cb, rb = centres[m.body_start[b]:m.body_start[b + 1]], m.ball_radius[m.body_start[b]:m.body_start[b + 1]]
        return float((np.sqrt(((ca[:, None] - cb[None]) ** 2).sum(axis=2)) - ra[:, None] - rb[None]).min())

    def _on_hand(self, body: int) -> bool:
        """Whether robot body ``body`` moves with the held object's hand (on its joint or below it)."""
        tree = self.robot.tree
        hand = int(tree.hand_joint[self.robot.hand_names.index(self.held.hand)])
        k = self.model.bodies[body].joint
        while k >= 0 and k != hand:
            k = int(tree.parent[k])
        return k == hand

    def pairs(self, held: bool = False) -> list:
        """The obstacle pairs (body, solid): the arm's, with ``held`` then the held object's and those
        of the object where it was put down (:attr:`solids`)."""
        return self.obstacle_pairs + (self.held_pairs + self.put_down_pairs if held else [])

    def skipped(self, step=None, held: bool = False) -> tuple[int, int]:
        """(from, to): the obstacle pairs of :meth:`pairs` ``(held=True)`` that give no row at skill
        step ``step`` (:func:`pbdqp.kinematics.clearance.skipped_pairs`, the compiled rollout's
        rule); without a step: the put-down object's with ``held`` (carried, not yet put down), every
        pair of the object without."""
        a, nh, nr = len(self.obstacle_pairs), len(self.held_pairs), len(self.put_down_pairs)
        if self.held is None:
            return 0, 0
        if step is not None:
            return clearance.skipped_pairs_py(np.array(self.limits(held=True)), float(step))
        return (a + nh, a + nh + nr) if held else (a, a + nh + nr)

    def pair_names(self, held: bool = False) -> list[str]:
        """A name per pair, obstacle pairs first (with ``held``, the held object's after the arm's,
        then those of the object where it was put down), then self pairs (the order of :meth:`clearances`)."""
        bodies = self.model.bodies
        return ([f"{bodies[i].name} – {self.solids[k].name}" for i, k in self.pairs(held)] +
                [f"{bodies[a].name} – {bodies[b].name}" for a, b in self.self_pairs])

    def witnesses(self, theta, geometry: str | None = None, jacobian: bool = False, held: bool = False, skip=(0, 0)):
        """The distances at θ (n_joints,) by coal, per pair (:meth:`pair_names`; with ``held`` the
        held object's obstacle pairs after the arm's; the obstacle pairs ``skip`` (from, to) left
        out) a list of (d, w_a, w_b, n)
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

        placed = [o.coal() for o in self.solids]
        pairs = self.pairs(held)
        out = [[distance(s, placed[k]) for s in of(i)] for i, k in pairs[:skip[0]] + pairs[skip[1]:]]
        out += [[distance(s, t) for s in of(a) for t in of(b)] for a, b in self.self_pairs]
        return out, (R, p, J)

    def clearances(self, theta, geometry: str | None = None, compiled: bool = True, held: bool = False) -> np.ndarray:
        """(n_pairs,) or (N, n_pairs) the pairs' distances in metres at θ (n_joints,) or (N, n_joints)
        (negative: penetration depth): with the constraint's geometry, or ``geometry="meshes"`` for
        the URDF's exact shapes by coal (a held object's own shape). The fitted balls' distances
        are the compiled closed forms (:func:`pbdqp.kinematics.clearance.ball_clearances`, ~10 µs a
        posture) unless ``compiled=False``, which asks coal for the same balls (~4 ms a posture).
        With ``held`` the held object's pairs too, as if it were on the hand at every θ, and the
        put-down object's, as if it were put down (:meth:`pair_names` ``(held=True)``; pick the
        steps: :meth:`clearances_along`)."""
        held = held and self.held is not None
        geometry = self.geometry if geometry is None else geometry
        if geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
        theta = np.asarray(theta, float)
        if geometry == "spheres" and compiled and clearance.compiled.available():
            thetas = kernel_array(theta.reshape(-1, self.robot.n_joints))
            tree, model = self._kernel_arrays(held)  # model: ball_joint, ball_centre, ball_radius, body_start, …
            out = np.empty((len(thetas), len(model[7]) + len(self.self_pairs)))  # model[7]: the obstacle pairs
            clearance.ball_clearances(thetas, *tree, *model[:4], *model[7:11], out)
            return out if theta.ndim == 2 else out[0]
        if theta.ndim == 2:
            return np.array([self.clearances(t, geometry, compiled, held) for t in theta]).reshape(len(theta), -1)
        return np.array([min(w[0] for w in pair) for pair in self.witnesses(theta, geometry, held=held)[0]])

    def clearances_along(self, theta, phase) -> np.ndarray:
        """(N, n_pairs) :meth:`clearances` of postures θ (N, n_joints) of a motion aimed at the phases
        ``phase`` (N,) (skill steps): with a held object, its pairs too (:meth:`pair_names`
        ``(held=True)``), inf where they give no row (:meth:`active_pairs`: it is not held, not yet
        put down)."""
        if self.held is None:
            return self.clearances(theta)
        clear = self.clearances(theta, held=True)
        on = self.active_pairs(phase)
        clear[:, :on.shape[1]][~on] = np.inf  # off the hand, or not yet put down: not its clearance
        return clear

    def active_pairs(self, phase) -> np.ndarray:
        """(N, n_obstacle_pairs) bool: which obstacle pairs of :meth:`pairs` ``(held=True)`` give rows
        at the postures of a motion aimed at ``phase`` (N,) (skill steps, each rounded as
        :attr:`pbdqp.qp.state.StepState.skill_step` is: :meth:`skipped`, whose ranges change only at
        the held object's first and stop steps: it is asked once per stretch between them)."""
        steps = np.rint(np.asarray(phase, float)).reshape(-1)
        on = np.ones((len(steps), len(self.pairs(held=True))), bool)
        first, stop = self.held.window if self.held.window is not None else (-np.inf, np.inf)
        stretch = (steps >= first).astype(int) + (steps >= stop)  # 0 before the grasp, 1 held, 2 put down
        for k in np.unique(stretch):
            at = stretch == k
            lo, hi = self.skipped(steps[np.argmax(at)])
            on[at, lo:hi] = False
        return on

    def held_clearances(self, theta, geometry: str = "meshes") -> np.ndarray:
        """(n_obstacles,) or (N, n_obstacles) the held object's distance to each obstacle, metres, at
        θ (n_joints,) or (N, n_joints), were it on the hand (pick the held steps: its ``window``), by
        coal: on its own shape (``"meshes"``, default) or its fitted balls (``"spheres"``)."""
        if self.held is None:
            raise ValueError(f"{self.name} has no held object")
        a = len(self.obstacle_pairs)
        out = self.clearances(theta, geometry, held=True)
        return out[..., a:a + len(self.held_pairs)]

    def put_down(self, motion) -> "Collisions":
        """These Collisions with the held object put down where ``motion`` lets go of it: a
        Reproduction (its last posture aimed at a held step, :meth:`HeldObject.held_along`) or a
        posture θ (n_joints,) at the release; the object's solid there
        (:meth:`HeldObject.put_down_at`) kept clear by the arm from the window's stop on."""
        if self.held is None or self.held.window is None:
            raise ValueError(f"{self.name} holds no object with a window: nothing is put down")
        if hasattr(motion, "theta") and hasattr(motion, "phase"):
            on = np.flatnonzero(self.held.held_along(motion.phase))
            if not on.size:
                raise ValueError(f"the motion never holds the {self.held.shape}: nothing is put down")
            theta = motion.theta[on[-1]]
        else:
            theta = finite_array("theta", motion, ndim=1)
            if theta.shape != (self.robot.n_joints,):
                raise ValueError(f"a release posture has {self.robot.n_joints} joints, got shape {theta.shape}")
        pose = self.robot.frame_kinematics(theta, [self.robot.frame_id(self.held.hand)], jacobian=False)[0][0]
        rest = self.held.put_down_at(pose.homogeneous)
        out = copy.copy(self)
        for key in ("_kernel", "_kernel_held"):
            out.__dict__.pop(key, None)
        out._put(rest)
        out.name = out._named()
        return out

    def _put(self, put_down) -> None:
        """Set the object put down (an obstacle, or None): :attr:`solids`, the solids the pairs name
        (the obstacles, then it), and its pairs, each moving body of the arm but the hand's that held it."""
        self.put_down_obstacle = put_down
        self.solids = self.obstacles + ([put_down] if put_down is not None else [])
        self.put_down_pairs = [] if put_down is None else \
            [(i, len(self.obstacles)) for i in self.moving if not self._on_hand(i)]

    def put_down_clearances(self, theta, geometry: str = "meshes") -> np.ndarray:
        """(N,) or () the put-down object's least distance to the arm (all but the hand that held it),
        metres, at θ (N, n_joints) or (n_joints,) (pick the steps after its release), by coal:
        its own shape and the URDF's meshes (``"meshes"``) or the fitted balls (``"spheres"``)."""
        if self.put_down_obstacle is None:
            raise ValueError(f"{self.name} has put nothing down")
        a = len(self.obstacle_pairs) + len(self.held_pairs)
        return self.clearances(theta, geometry, held=True)[..., a:a + len(self.put_down_pairs)].min(axis=-1)

    def _kernel_arrays(self, held: bool = False) -> tuple:
        """(tree, model): the robot's tree (:meth:`pbdqp.kinematics.tree.KinematicTree.arrays`) and the
        12 arrays of the balls and pairs of :meth:`distance_model` (with ``held``, the held object's
        obstacle pairs too), as the compiled passes take them (made once; the model's entries are
        named by their place in :meth:`distance_model`)."""
        key = "_kernel_held" if held else "_kernel"
        if key not in self.__dict__:
            self.__dict__[key] = (self.robot.tree.arrays(), tuple(kernel_array(a) for a in self.ball_arrays(self.robot, held)))
        return self.__dict__[key]

    def rows(self, theta, compiled: bool = True, held: bool = False, step=None):
        """(g (m, n_joints), d (m,)): ∂d/∂θ and d of every distance closer than ``activation`` at θ
        (each ball, or each pair of balls, with ``"spheres"``; each pair of bodies with ``"meshes"``):
        the arm's, with ``held`` the held object's too, at skill step ``step`` those its rule gives
        then (:meth:`skipped`: the held object's while it is held, the put-down object's after).
        The fitted balls' rows are the compiled closed forms
        (:func:`pbdqp.kinematics.clearance.distance_gradients`) unless ``compiled=False``, which
        asks coal for the witness points of the same balls."""
        held = (held or step is not None) and self.held is not None
        skip = self.skipped(step, held) if held else (0, 0)
        if self.geometry == "spheres" and compiled and clearance.compiled.available():
            tree, model = self._kernel_arrays(held)
            theta = kernel_array(np.asarray(theta, float).reshape(self.robot.n_joints))
            m_max = clearance.distance_count(model[3], model[7], model[10])  # body_start, obstacle_pairs, self_pairs
            g, d = np.empty((m_max, self.robot.n_joints)), np.empty(m_max)
            m = clearance.distance_gradients(theta, *tree, *model[:11], self.activation, g, d, np.empty((m_max, 2), dtype=np.int64),
                                             *skip)
            return g[:m], d[:m]
        found, (R, p, J) = self.witnesses(theta, jacobian=True, held=held, skip=skip)
        bodies = self.model.bodies
        pairs = self.pairs(held)
        pairs = pairs[:skip[0]] + pairs[skip[1]:]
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
        ``held``, the held object's obstacle pairs after the arm's, then the put-down object's:
        :meth:`pairs`, and :meth:`limits` saying when they give rows)."""
        if robot is not self.robot and robot.identity() != self.robot.identity():
            raise ValueError(f"{self.name} was made for {self.robot!r}, not {robot!r}")
        m = self.model
        kinds = np.array([o.kind for o in self.solids], dtype=np.int64)
        params = np.array([o.params for o in self.solids], dtype=float).reshape(-1, 15)
        return (m.ball_joint, m.ball_centre, m.ball_radius, m.body_start, m.body_joint, m.body_centre, m.body_radius,
                np.array(self.pairs(held), dtype=np.int64).reshape(-1, 2), kinds, params,
                np.array(self.self_pairs, dtype=np.int64).reshape(-1, 2), np.array(self.limits(held)))

    def limits(self, held: bool = False) -> list:
        """The distance model's limits: [margin + allowance, activation, sliding weight, allowance],
        with ``held`` (and a held object) then [where its pairs start, how many, its first held
        step, its stop step, how many put-down pairs follow] (floats; ±inf without a window: held at
        every step): what :func:`pbdqp.kinematics.clearance.skipped_pairs` reads, in the compiled
        rollout and here (:meth:`skipped`), at the aimed step rounded (``state.skill_step``)."""
        out = [self.margin + self.allowance, self.activation, sliding.WEIGHT if self.slide else 0.0, self.allowance]
        if not held or self.held is None:
            return out
        first, stop = self.held.window if self.held.window is not None else (-np.inf, np.inf)
        return out + [float(len(self.obstacle_pairs)), float(len(self.held_pairs)), float(first), float(stop),
                      float(len(self.put_down_pairs))]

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
        join at the steps it is held, the put-down object's after (:meth:`skipped` at ``state.skill_step``)."""
        g, d = self.rows(state.theta, step=state.skill_step if self.held is not None else None)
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
        a, nh, nr = len(self.obstacle_pairs), len(self.held_pairs), len(self.put_down_pairs)
        given = [(a, a + nh + nr), (a + nh, a + nh + nr), (a, a + nh)] if self.held is not None else [(0, 0)]
        for skip in given:  # the rows given: the arm's; with the held object's; with the put-down object's
            tree, model = self._kernel_arrays(self.held is not None)
            m_max = clearance.distance_count(model[3], model[7], model[10])  # body_start, obstacle_pairs, self_pairs
            g, d, which = np.empty((m_max, n)), np.empty(m_max), np.empty((m_max, 2), dtype=np.int64)
            m = clearance.distance_gradients(theta, *tree, *model[:11], self.activation, g, d, which, *skip)
            if m == len(h):
                break
        if m != len(h):
            raise ValueError(f"{self.name}: {len(h)} rows given for the {m} this posture has")
        n_tree, nx = len(tree[0]), self.robot.n_x
        return clearance.arc_corrections(theta, kernel_array(u, float), kernel_array(S, float), tree, model[0], model[1],
                                         model[2], model[8], model[9], model[11], which, d, G, h, 0, m,
                                         np.empty((n_tree, 3, 3)), np.empty((n_tree, 3)), np.empty(nx), np.empty((nx, n)),
                                         np.empty((3, 3)), np.empty((3, 3)), np.empty((len(model[0]), 3)), np.empty(3), np.empty(n))

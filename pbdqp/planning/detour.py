"""A detour around the obstacles that block a skill: planned in joint space, refined under the
learned cost.

The greedy controller keeps its distance rows (:class:`pbdqp.qp.Collisions`) but cannot go round
an obstacle placed across the learned motion: it is held at the margin and the moments after it are
missed (:mod:`pbdqp.control.blocking`). :func:`detour` then

1. reproduces the skill without the distance rows (the learned motion, on the skill's clock) and
   finds the stretches of it that come within ``margin + allowance`` of an obstacle (or of the
   robot itself), each widened by :data:`PAD` of the skill on each side to postures that keep
   clear (a stretch that stays near to the end ends at a clear posture with the learned motion's
   last hand pose, found by Gauss–Newton steps under the distance rows);
2. plans a collision-free joint-space path between the two ends of each stretch with
   an OMPL planner (RRT-Connect by default), every state and every edge — at :data:`RESOLUTION`
   rad — at least :data:`BUFFER` beyond the rows' margin (the fitted balls' distances, compiled:
   :meth:`pbdqp.qp.Collisions.clearances`), within the joint limits; the path is shortcut by
   OMPL's simplifier and spread over the stretch's steps by its length;
3. refines the learned motion with the planned stretches by the whole-horizon optimiser
   (:func:`pbdqp.optimize_trajectory` with ``start=``, in the joint space): the total imitation
   metric H (eq. 12) under the exact distance rows and the robot's limits, each step taken only where
   every posture keeps the margin, so the result is as close to the demonstrations as the obstacle
   allows.

When the greedy reproduction is not blocked it is returned as it is (no plan is made).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Sequence

import numpy as np
import qpsolvers
from numpy.typing import ArrayLike

from ..control.horizon import optimize_trajectory
from ..control.metric import MAX_PRECISION
from ..control.prepared import motion_constraints
from ..control.reproduction import Reproduction, reproduce
from ..qp.collisions import Collisions
from ..qp.constraints import VelocityLimits
from ..qp.space import homing_of

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..learning.model import Skill

#: OMPL's geometric planners :func:`detour` can run (``planner=``)
PLANNERS = ("RRTConnect", "RRT", "RRTstar", "InformedRRTstar", "BITstar", "AORRTC")
#: seconds a planner may search
PLAN_TIME = 2.0
#: metres beyond a Collisions' margin + allowance every planned posture keeps (room for the refine's
#: linearised rows)
BUFFER = 0.005
#: radians: the longest joint-space move between two checked states along a planned edge
RESOLUTION = 0.01
#: how many times the learned stretch's steps a planned stretch may take at most (``_steps``)
SLOWER = 4.0
#: the detour's joint speeds at most this times the learned motion's fastest (``pace=``)
PACE = 1.0
#: rad/s: the least speed cap ``pace`` gives a joint (one the learned motion hardly moves)
MIN_SPEED = 0.2
#: plans made at most when the refined motion misses a moment (``attempts=``)
ATTEMPTS = 3
#: the part of the skill (of its T steps) by which the planned stretch reaches beyond the postures
#: that come near an obstacle, on each side
PAD = 0.05


def detour(skill: Skill, robot: Robot, object_position: ArrayLike | None, constraints: Sequence = (),
           planner: str = "RRTConnect", plan_time: float = PLAN_TIME, limits: bool = True, solver: str = "piqp",
           iterations: int = 20, tol: float = 1e-6, attempts: int = ATTEMPTS, pace: float | None = PACE,
           frames: dict | None = None, max_precision: float = MAX_PRECISION, verbose: bool = False, seed: int = 0) -> Reproduction:
    """Reproduce ``skill``, going around the obstacles that block the greedy controller (module docstring).

    Parameters
    ----------
    skill, robot, object_position, frames, max_precision : as :func:`pbdqp.reproduce`
    constraints : the constraints kept; at least one :class:`pbdqp.qp.Collisions` (what to go round)
    planner : one of :data:`PLANNERS` (OMPL's geometric planners)
    plan_time : seconds the planner may search (> 0)
    limits : as :func:`pbdqp.reproduce` (the robot's joint, velocity and acceleration limits)
    solver, iterations, tol : the refine's, as :func:`pbdqp.optimize_trajectory` (``iterations=0``:
        the planned motion itself, judged; it stops when an iteration lowers the objective by less
        than ``tol`` of it: 1e-6, where the Panda's refine has settled to 4 digits)
    attempts : plans made at most: the planner samples at random and its path decides which way the
        refine goes round, so where the refined motion misses a moment a new plan is made and refined
        (the first that meets every moment is returned, else the one of least total H)
    pace : no joint of the detour moves faster than ``pace`` times the learned motion's fastest
        speed of that joint (a :class:`pbdqp.qp.VelocityLimits` in the refine, and the planned
        stretches given the steps that keep it; 1 by default: a detour goes round no faster than the
        demonstrations went, not at the robot's limits, which a servo lags by centimetres at the
        hand); None: the robot's limits only
    verbose : print the refine's iterations
    seed : whole number ≥ 0 seeding OMPL's sampling: a call with the same seed plans the same paths
        (OMPL draws every planner's random seeds from one generator, reseeded here with seed + 1,
        as it takes no 0; that generator is the process's: OMPL planning of your own after a detour
        draws from it too); another seed, other paths

    Returns
    -------
    Reproduction. ``stats["detour"]`` is None when the greedy reproduction was not blocked (and it
    is returned), else a dict: "planned" (bool), "why" (when no plan was made), "planner",
    "stretches" (the first and last step of each planned stretch; none when the learned motion
    itself keeps clear, which is then refined under the rows), "attempts" (plans refined),
    "plan_time" and "refine_time" (s, all attempts), "states" (of the simplified paths), "blocked"
    (the greedy reproduction's :attr:`Reproduction.blocked`), "refined" False when the refine
    missed a moment and the planned motion itself (clear by construction) meets them all: that
    one is returned, never a blocked one when a clear one was planned.
    When no plan is found the greedy reproduction is returned, blocked, with the reason.

    Raises
    ------
    ValueError
        No Collisions among the constraints, an unknown planner, a plan_time that is not > 0,
        attempts not a whole number ≥ 1, a seed not a whole number ≥ 0.
    ImportError
        OMPL is not installed (``pip install ompl``; wheels for Linux).
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; detour runs OMPL's {', '.join(PLANNERS)}")
    if not (isinstance(plan_time, (int, float)) and plan_time > 0):
        raise ValueError(f"plan_time must be seconds > 0, got {plan_time!r}")
    if not (isinstance(attempts, (int, np.integer)) and attempts >= 1):
        raise ValueError(f"attempts must be a whole number ≥ 1, got {attempts!r}")
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise ValueError(f"seed must be a whole number ≥ 0, got {seed!r}")
    if pace is not None and not (isinstance(pace, (int, float)) and pace > 0):
        raise ValueError(f"pace must be a number > 0 (or None), got {pace!r}")
    constraints = motion_constraints(robot, constraints, limits)
    collisions = [c for c in constraints if isinstance(c, Collisions)]
    if not collisions:
        raise ValueError("detour goes round what a pbdqp.qp.Collisions constraint keeps the robot clear of: "
                         "give one among the constraints")
    greedy = reproduce(skill, robot, object_position, constraints=constraints, limits=False, frames=frames,
                       max_precision=max_precision)
    if greedy.blocked is None:
        greedy.stats["detour"] = None
        return greedy
    said = {"planned": False, "planner": planner, "blocked": greedy.blocked, "plan_time": 0.0, "states": 0}
    seed_planners(seed)
    others = [c for c in constraints if not isinstance(c, Collisions)]
    free = reproduce(skill, robot, object_position, constraints=others, limits=False, frames=frames,
                     max_precision=max_precision, phase=False, homing=homing_of(constraints))  # the collisions' controller's
    bounds = joint_bounds(robot, constraints)
    dt = float(skill.t[1] - skill.t[0])
    speed = np.full(robot.n_joints, np.inf)  # rad/s, each joint's cap in the detour
    if pace is not None:
        speed = pace * np.maximum(np.abs(np.diff(free.theta, axis=0)).max(axis=0) / dt, MIN_SPEED)
        constraints = constraints + [VelocityLimits(speed)]
    room = _room(free.theta, collisions, steps=np.arange(len(free.theta)))
    clear = room >= 0.0
    if not clear[0]:
        said["why"] = "the start posture is within the margin of an obstacle: there is no clear posture to plan from"
        greedy.stats["detour"] = said
        return greedy
    # the postures a planned path passes through: the learned ones where clear, else a clear posture
    # with the learned hand pose (the ends of the stretches, and the moments inside them)
    through = {int(m["step"]): None for m in free.moments}
    stretches = _stretches(clear, skill.T, [k for k in through if k < skill.T - 1])
    roomy = room >= BUFFER  # a planner's valid state as it is
    for k in {k for stretch in stretches for k in stretch}:
        through[k] = free.theta[k] if roomy[k] else _clear_posture(robot, free.theta[k], collisions, bounds, step=k)
    if stretches and through[stretches[-1][1]] is None:  # near an obstacle to the end, and no clear posture with the learned last hand pose
        said["why"] = "the learned motion ends within the margin of an obstacle and no posture with its hand pose keeps clear"
        greedy.stats["detour"] = said
        return greedy
    stretches = _joined(stretches, through)

    def at(k):  # the posture of step k a seed passes through
        return through[k] if through.get(k) is not None else free.theta[k]

    said["stretches"], said["refine_time"], best = stretches, 0.0, None
    for attempt in range(1, attempts + 1):  # a new plan where the refined one misses a moment
        postures, phases, cursor = [], [], 0  # the seed, and the skill step each of its postures is aimed at
        for first, last in stretches:
            step, held = _stretch_step(collisions, first, last)  # carried from the stretch's first step on (not if picked up at its last)
            room = _room(np.array([at(first), at(last)]), collisions, step=step)
            if held and room.min() < 0.0:  # the object is picked up or put down there, within an obstacle's margin
                said["why"] = (f"the held object keeps less than the margin from an obstacle at an end of steps {first}–{last}, "
                               "where it is picked up or put down: no path carrying it can keep the margin")
                break
            t0 = time.perf_counter()
            # the buffer where both ends have it, else what they keep (a planner's ends must be valid states)
            path = plan_path(robot, at(first), at(last), collisions, bounds, planner, plan_time, step=step,
                             buffer=float(np.clip(room.min(), 0.0, BUFFER)))
            said["plan_time"] += time.perf_counter() - t0
            if path is None:
                said["why"] = f"{planner} found no path around within {plan_time:g} s (steps {first}–{last})"
                break
            said["states"] += len(path)
            if first > cursor:  # the learned motion between two stretches (from the end of the last one)
                postures += [at(cursor)] + list(free.theta[cursor + 1:first])
                phases += list(range(cursor, first))
            n = _steps(path, free.theta[first:last + 1], speed * dt)
            postures += list(along(path, n + 1)[:-1])
            phases += list(np.linspace(first, last, n + 1)[:-1])
            cursor = last
        else:
            postures += [at(cursor)] + list(free.theta[cursor + 1:])
            phases += list(range(cursor, skill.T))
            t0 = time.perf_counter()
            rep = optimize_trajectory(skill, robot, object_position, constraints, space="joint", limits=False, solver=solver,
                                      iterations=iterations, tol=tol, frames=frames, max_precision=max_precision,
                                      start=np.array(postures), start_phase=np.array(phases, float), verbose=verbose)
            said["refine_time"] += time.perf_counter() - t0
            said["attempts"] = attempt
            if not rep.reached:  # the refine missed a moment: the planned motion as it is, clear by construction, if it meets them
                seed = optimize_trajectory(skill, robot, object_position, constraints, space="joint", limits=False, solver=solver,
                                           iterations=0, frames=frames, max_precision=max_precision, start=np.array(postures),
                                           start_phase=np.array(phases, float))
                if seed.reached:
                    rep = seed
                    said["refined"] = False
            if best is None or (rep.reached, -rep.stats["H_total"]) > (best.reached, -best.stats["H_total"]):
                best = rep
            if rep.reached:
                break
    if best is None:
        greedy.stats["detour"] = said
        return greedy
    said["planned"] = True
    said.pop("why", None)
    best.stats["detour"] = said
    return best


def along(path: np.ndarray, n: int) -> np.ndarray:
    """n postures (n, n_joints) spread evenly by joint-space length along the polyline ``path``
    (m, n_joints), its ends kept: every posture lies on a checked edge."""
    path = np.asarray(path, float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if s[-1] == 0.0:
        return np.repeat(path[:1], n, axis=0)
    at = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(at, s, path[:, i]) for i in range(path.shape[1])])


def _steps(path, learned, step) -> int:
    """The steps a planned stretch takes: the learned stretch's (len(learned) − 1), times the planned
    path's joint-space length over the learned one's where longer (at most :data:`SLOWER` times),
    and at least as many as keep every joint's move per step within ``step`` (n_joints,) radians
    along the path: a detour longer than the learned motion goes at the learned motion's pace."""
    n = len(learned) - 1
    length = lambda p: float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())  # noqa: E731
    n = int(np.ceil(n * min(max(length(path) / max(length(learned), 1e-9), 1.0), SLOWER)))
    while n < SLOWER * (len(learned) - 1) and np.any(np.abs(np.diff(along(path, n + 1), axis=0)) > step):
        n = int(np.ceil(1.25 * n))
    return n


def _clear(theta, collisions, extra: float, step=None) -> np.ndarray:
    """(N,) whether each posture keeps every Collisions' margin + allowance + extra (at skill step
    ``step``, a held or put-down object's too: :func:`_room`)."""
    return _room(theta, collisions, step=step) >= extra


def _room(theta, collisions, steps=None, step=None) -> np.ndarray:
    """(N,) metres each posture keeps beyond every Collisions' margin + allowance (the least over
    them), a held object's (:class:`pbdqp.geometry.held.HeldObject`) too at the skill steps
    ``steps`` (N,) it is held at, the object where it was put down at those after its release
    (:meth:`pbdqp.qp.Collisions.clearances_along`); every posture taken at skill step ``step``
    when given."""
    if step is not None:
        steps = np.full(len(theta), float(step))
    room = np.full(len(theta), np.inf)
    for c in collisions:
        clear = c.clearances_along(theta, steps) if steps is not None else c.clearances(theta)
        room = np.minimum(room, clear.min(axis=1, initial=np.inf) - c.margin - c.allowance)
    return room


def _stretch_step(collisions, first: int, last: int) -> tuple[int, bool]:
    """(step, carried): the skill step whose obstacle pairs a path planned over steps first … last
    keeps — the first of first … last − 1 a held object is on its hand at (carried: it is carried
    from there on, the planned stretch keeps its margin all along), else ``first`` (before its grasp:
    the arm's; after its release: with the object where it was put down)."""
    for c in collisions:
        if c.held is not None:
            on = np.flatnonzero(c.held.held_at(np.arange(first, last)))
            if on.size:
                return int(first + on[0]), True
    return int(first), False


def _stretches(clear, T, moments=()):
    """The stretches (first, last) of steps to plan: each run of postures near an obstacle widened by
    :data:`PAD` of the skill on each side and moved out to clear postures, overlapping ones merged,
    then split at the steps of ``moments`` inside them (a planned path passes through the grasp the
    demonstrations agree on); a run near an obstacle to the end ends at T − 1 (not clear).
    ``clear[0]`` holds."""
    pad = max(1, int(round(PAD * (T - 1))))
    near = np.flatnonzero(~clear)
    out = []
    for run in np.split(near, np.flatnonzero(np.diff(near) > 1) + 1) if near.size else []:
        first = max(int(run[0]) - pad, 0)
        while not clear[first]:
            first -= 1
        last = min(int(run[-1]) + pad, T - 1)
        while last < T - 1 and not clear[last]:
            last += 1
        if out and first <= out[-1][1]:
            first = out.pop()[0]
        out.append((first, last))
    split = []
    for first, last in out:
        ends = [first] + sorted(k for k in moments if first < k < last) + [last]
        split += list(zip(ends[:-1], ends[1:]))
    return split


def _joined(stretches, through):
    """The stretches with those that meet at a posture no clear one was found for joined into one."""
    out = []
    for first, last in stretches:
        if out and out[-1][1] == first and through[first] is None:
            first = out.pop()[0]
        out.append((first, last))
    return out


def _clear_posture(robot, theta, collisions, bounds, iterations: int = 50, step=None):
    """A posture near θ with the same hand coordinates (to 0.1 mm) that keeps :data:`BUFFER` beyond
    every Collisions' margin + allowance (at skill step ``step``, a held or put-down object's too),
    within ``bounds``, or None: Gauss–Newton steps
    min ‖J Δ − (x* − x)‖² + 10⁻⁴ ‖Δ‖² under the distance rows linearised at each iterate (daqp)."""
    target = robot.hands(theta)
    lower, upper = bounds
    theta = np.array(theta, float)
    for _ in range(iterations):
        x, J = robot.hands_and_jacobian(theta)
        if np.abs(x - target).max() <= 1e-4 and _clear(theta[None], collisions, BUFFER, step=step)[0]:
            return theta
        G, h = [], []
        for c in collisions:
            g, d = c.rows(theta, step=step)
            G.append(-g)
            h.append(d - c.margin - c.allowance - 1.5 * BUFFER)
        P = J.T @ J + 1e-4 * np.eye(len(theta))
        q = -J.T @ (target - x)
        G, h = np.vstack(G), np.concatenate(h)
        delta = qpsolvers.solve_qp(P, q, G if len(h) else None, h if len(h) else None, lb=np.maximum(lower - theta, -0.1),
                                  ub=np.minimum(upper - theta, 0.1), solver="daqp")
        if delta is None:
            return None
        theta = theta + delta
    return None


def joint_bounds(robot, constraints):
    """(lower, upper) radians the planned postures keep: the robot's own, narrowed by the posture
    bounds of every constraint that has them (:meth:`pbdqp.qp.Constraint.posture_bounds`)."""
    lower, upper = robot.lower.copy(), robot.upper.copy()
    for c in constraints:
        box = c.posture_bounds(robot)
        if box is not None:
            lower, upper = np.maximum(lower, box[0]), np.minimum(upper, box[1])
    return lower, upper


def ompl_modules():
    """OMPL's (base, geometric, util) modules, its log at warnings; an ImportError that says how to
    install it on a platform without its wheels."""
    try:
        from ompl import base as ob, geometric as og, util as ou
    except ImportError as exc:  # a platform without OMPL's wheels
        raise ImportError("detour plans with OMPL: pip install ompl (wheels for Linux, x86_64 and aarch64)") from exc
    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    return ob, og, ou


def seed_planners(seed: int) -> None:
    """Reseed the generator OMPL draws every new planner's and sampler's random seed from (seed + 1:
    OMPL takes no 0), so that the plans made after it are the same for the same seed. OMPL says
    that generation had started when an earlier plan drew from it: those earlier instances are not
    used again, so the message is silenced."""
    _, _, ou = ompl_modules()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) + 1)
    finally:
        ou.setLogLevel(ou.LogLevel.LOG_WARN)


def plan_path(robot, start, goal, collisions, bounds, planner: str = "RRTConnect", plan_time: float = 1.0, step=None,
              buffer: float = BUFFER):
    """A joint-space path (m, n_joints) from ``start`` to ``goal`` whose states and edges keep
    ``buffer`` metres (default :data:`BUFFER`) beyond every Collisions' margin + allowance, at skill
    step ``step`` those of a held object too (carried along the path when it is held there, put
    down where it was after its release: :meth:`pbdqp.qp.Collisions.skipped`; None: the arm's),
    within ``bounds``; None if the planner finds none in ``plan_time`` s, and at once when
    ``start`` or ``goal`` itself is not such a state (OMPL would wait out ``plan_time`` sampling
    for a valid goal)."""
    if not _clear(np.clip(np.array([start, goal], float), *bounds), collisions, buffer, step=step).all():
        return None
    ob, og, _ = ompl_modules()
    n = robot.n_joints
    lower, upper = bounds
    space = ob.RealVectorStateSpace(n)
    box = ob.RealVectorBounds(n)
    for i in range(n):
        box.setLow(i, float(lower[i]))
        box.setHigh(i, float(upper[i]))
    space.setBounds(box)
    setup = og.SimpleSetup(space)

    def valid(state) -> bool:
        theta = np.array([state[i] for i in range(n)])
        return bool(_clear(theta[None], collisions, buffer, step=step)[0])

    setup.setStateValidityChecker(valid)
    info = setup.getSpaceInformation()
    space.setup()
    info.setStateValidityCheckingResolution(RESOLUTION / space.getMaximumExtent())
    ends = [space.allocState(), space.allocState()]
    for state, theta in zip(ends, (start, goal)):
        for i in range(n):
            state[i] = float(np.clip(theta[i], lower[i], upper[i]))
    setup.setStartAndGoalStates(ends[0], ends[1])
    setup.setPlanner(getattr(og, planner)(info))
    setup.solve(float(plan_time))
    if not setup.haveExactSolutionPath():
        return None
    setup.simplifySolution()
    path = setup.getSolutionPath()
    return np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])

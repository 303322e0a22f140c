"""A detour around the obstacles that block a skill: planned in joint space, refined under the
learned cost.

The greedy controller keeps its distance rows (:class:`pbdqp.qp.Collisions`) but cannot go round
an obstacle placed across the learned motion: it is held at the margin and the moments after it are
missed (:mod:`pbdqp.control.blocking`). :func:`detour` then

1. reproduces the skill without the distance rows (the learned motion, on the skill's clock) and
   finds the stretch of it that comes within ``margin + allowance`` of an obstacle (or of the robot
   itself), widened by :data:`PAD` of the skill on each side to postures that keep clear;
2. plans a collision-free joint-space path between those two postures of the learned motion with
   an OMPL planner (RRT-Connect by default), every state and every edge — at :data:`RESOLUTION`
   rad — at least :data:`BUFFER` beyond the rows' margin (the fitted balls' distances, compiled:
   :meth:`pbdqp.qp.Collisions.clearances`), within the joint limits; the path is shortcut by
   OMPL's simplifier and spread over the stretch's steps by its length;
3. refines the learned motion with the planned stretch by the whole-horizon optimiser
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
from numpy.typing import ArrayLike

from ..control.horizon import optimize_trajectory
from ..control.metric import MAX_PRECISION
from ..control.prepared import motion_constraints
from ..control.reproduction import Reproduction, reproduce
from ..qp.collisions import Collisions
from ..qp.constraints import JointLimits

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
#: the part of the skill (of its T steps) by which the planned stretch reaches beyond the postures
#: that come near an obstacle, on each side
PAD = 0.05


def detour(skill: Skill, robot: Robot, object_position: ArrayLike | None, constraints: Sequence = (),
           planner: str = "RRTConnect", plan_time: float = PLAN_TIME, limits: bool = True, solver: str = "piqp",
           iterations: int = 30, frames: dict | None = None, max_precision: float = MAX_PRECISION,
           verbose: bool = False) -> Reproduction:
    """Reproduce ``skill``, going around the obstacles that block the greedy controller (module docstring).

    Parameters
    ----------
    skill, robot, object_position, frames, max_precision : as :func:`pbdqp.reproduce`
    constraints : the constraints kept; at least one :class:`pbdqp.qp.Collisions` (what to go round)
    planner : one of :data:`PLANNERS` (OMPL's geometric planners)
    plan_time : seconds the planner may search (> 0)
    limits : as :func:`pbdqp.reproduce` (the robot's joint, velocity and acceleration limits)
    solver, iterations : the refine's, as :func:`pbdqp.optimize_trajectory` (``iterations=0``: the
        planned motion itself, judged)
    verbose : print the refine's iterations

    Returns
    -------
    Reproduction. ``stats["detour"]`` is None when the greedy reproduction was not blocked (and it
    is returned), else a dict: "planned" (bool), "why" (when no plan was made), "planner",
    "stretch" (the first and last step replaced), "plan_time" and "refine_time" (s), "states" (of
    the simplified path), "blocked" (the greedy reproduction's :attr:`Reproduction.blocked`).
    When no plan is found the greedy reproduction is returned, blocked, with the reason.

    Raises
    ------
    ValueError
        No Collisions among the constraints, an unknown planner, a plan_time that is not > 0.
    ImportError
        OMPL is not installed (``pip install ompl``; wheels for Linux).
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; detour runs OMPL's {', '.join(PLANNERS)}")
    if not (isinstance(plan_time, (int, float)) and plan_time > 0):
        raise ValueError(f"plan_time must be seconds > 0, got {plan_time!r}")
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
    said = {"planned": False, "planner": planner, "blocked": greedy.blocked}
    others = [c for c in constraints if not isinstance(c, Collisions)]
    free = reproduce(skill, robot, object_position, constraints=others, limits=False, frames=frames,
                     max_precision=max_precision, phase=False)
    clear = _clear(free.theta, collisions, 0.0)
    near = np.flatnonzero(~clear)
    if near.size == 0:  # the learned motion itself keeps clear: refine it under the rows
        seed, said["stretch"], said["plan_time"], said["states"] = free.theta, None, 0.0, 0
    else:
        first, last = _stretch(clear, near, skill.T)
        if first is None or last is None:
            where = "starts" if first is None else "ends"
            said["why"] = f"the learned motion {where} within the margin of an obstacle: there is no clear posture to plan from"
            greedy.stats["detour"] = said
            return greedy
        t0 = time.perf_counter()
        path = _plan(robot, free.theta[first], free.theta[last], collisions, _bounds(robot, constraints), planner, plan_time)
        said["plan_time"], said["stretch"] = time.perf_counter() - t0, (first, last)
        if path is None:
            said["why"] = f"{planner} found no path around within {plan_time:g} s"
            greedy.stats["detour"] = said
            return greedy
        said["states"] = len(path)
        seed = free.theta.copy()
        seed[first:last + 1] = along(path, last - first + 1)
    t0 = time.perf_counter()
    rep = optimize_trajectory(skill, robot, object_position, constraints, space="joint", limits=False, solver=solver,
                              iterations=iterations, frames=frames, max_precision=max_precision, start=seed, verbose=verbose)
    said["refine_time"], said["planned"] = time.perf_counter() - t0, True
    rep.stats["detour"] = said
    return rep


def along(path: np.ndarray, n: int) -> np.ndarray:
    """n postures (n, n_joints) spread evenly by joint-space length along the polyline ``path``
    (m, n_joints), its ends kept: every posture lies on a checked edge."""
    path = np.asarray(path, float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if s[-1] == 0.0:
        return np.repeat(path[:1], n, axis=0)
    at = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(at, s, path[:, i]) for i in range(path.shape[1])])


def _clear(theta, collisions, extra: float) -> np.ndarray:
    """(N,) whether each posture keeps every Collisions' margin + allowance + extra."""
    ok = np.ones(len(theta), bool)
    for c in collisions:
        ok &= c.clearances(theta).min(axis=1, initial=np.inf) >= c.margin + c.allowance + extra
    return ok


def _stretch(clear, near, T):
    """The first and last step of the stretch to plan: :data:`PAD` of the skill before the first
    posture near an obstacle and after the last one, moved out to clear postures (None where the
    motion has none on that side)."""
    pad = max(1, int(round(PAD * (T - 1))))
    first = max(int(near[0]) - pad, 0)
    while first >= 0 and not clear[first]:
        first -= 1
    last = min(int(near[-1]) + pad, T - 1)
    while last < T and not clear[last]:
        last += 1
    return (first if first >= 0 else None), (last if last < T else None)


def _bounds(robot, constraints):
    """(lower, upper) radians the planned postures keep: the tightest JointLimits among the
    constraints, else the robot's own."""
    lower, upper = robot.lower.copy(), robot.upper.copy()
    for c in constraints:
        if isinstance(c, JointLimits):
            lo, hi = c.posture_bounds(robot)
            lower, upper = np.maximum(lower, lo), np.minimum(upper, hi)
    return lower, upper


def _plan(robot, start, goal, collisions, bounds, planner, plan_time):
    """A joint-space path (m, n_joints) from ``start`` to ``goal`` whose states and edges keep
    :data:`BUFFER` beyond every Collisions' margin + allowance, within ``bounds``; None if the
    planner finds none in ``plan_time`` s."""
    try:
        from ompl import base as ob, geometric as og, util as ou
    except ImportError as exc:  # a platform without OMPL's wheels
        raise ImportError("detour plans with OMPL: pip install ompl (wheels for Linux, x86_64 and aarch64)") from exc
    ou.setLogLevel(ou.LogLevel.LOG_WARN)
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
        return bool(_clear(theta[None], collisions, BUFFER)[0])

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

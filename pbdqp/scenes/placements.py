"""Obstacles placed across a task's transport: walls, boxes and posts its demonstrations never saw.

The obstacle issue's distribution: for a pick-and-place skill, the hand's path while it holds the
object (from the gripper's closing to its opening, the skill's own reproduction without obstacles)
is crossed by an obstacle standing on the table, drawn from a seed:

- where: at a fraction 0.25–0.75 of the transport's length along the path;
- how high: its top 1–8 cm above the hand's path there (the learned motion goes through it);
- how wide: 4–40 cm across the path (a wall 2 cm thick along it, a box 6–12 cm deep, or a post
  4–8 cm square), turned to face the path;
- standing on the table: from the held object's resting level (its grasp point less half its
  height) up.

A placement whose obstacle keeps less than the margin from the learned grasp or release postures
(arm or held object) is drawn again (:func:`across_transport`): the task must stay possible in
principle. Whether a way round exists is then decided by a long search (:func:`passable`: OMPL, the
detour's own validity checker).

Their counterpart, :func:`over_put_down`: the same obstacles drawn over the put-down end of the
transport (0.9–1.0 along it) and kept only where the object, put down, would keep less than the
margin from it: a task that cannot be done at this margin, which a reproduction must say is blocked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.held import grasp_window
from ..geometry.shapes import Box

#: the obstacle kinds drawn
KINDS = ("wall", "box", "post")
#: metres: a wall's thickness along the path
WALL = 0.02


@dataclass
class Placement:
    """One obstacle across the transport and what it was drawn with (metres)."""

    obstacle: Box
    kind: str
    fraction: float
    above: float
    width: float
    seed: int


def transport(hands: np.ndarray, commands: np.ndarray, hand: int = 0) -> np.ndarray:
    """The hand's positions (k, 3) over the steps its gripper holds (:func:`grasp_window`) of a
    motion's hand coordinates ``hands`` (T, 3 n_hands) and the gripper commands (T, n_hands)."""
    window = grasp_window(commands, hand)
    if window is None:
        raise ValueError("the skill's gripper never closes: there is no transport to place an obstacle across")
    return hands[window[0]:window[1], 3 * hand:3 * hand + 3]


#: where along the transport (fractions of its length) :func:`across_transport` places obstacles
ACROSS = (0.25, 0.75)
#: where :func:`over_put_down` places them: over the end where the object is put down
PUT_DOWN = (0.9, 1.0)


def place(path: np.ndarray, table: float, rng: np.random.Generator, kind: str | None = None, seed: int = 0,
          along: tuple = ACROSS) -> Placement:
    """An obstacle across the transport ``path`` (k, 3) standing on the table at height ``table``
    (metres; module docstring), drawn with ``rng`` at a fraction ``along`` (lo, hi) of the path's length."""
    kind = KINDS[int(rng.integers(len(KINDS)))] if kind is None else kind
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= 0:
        raise ValueError("the transport does not move: there is no path to place an obstacle across")
    fraction = float(rng.uniform(*along))
    k = int(np.clip(np.searchsorted(arc, fraction * arc[-1]), 1, len(path) - 1))
    centre = path[k]
    along = path[min(k + 1, len(path) - 1)] - path[k - 1]
    along[2] = 0.0
    if np.linalg.norm(along) < 1e-9:  # a vertical stretch: face the transport's overall direction
        along = path[-1] - path[0]
        along[2] = 0.0
    yaw = float(np.arctan2(along[1], along[0])) if np.linalg.norm(along) > 1e-9 else 0.0
    above = float(rng.uniform(0.01, 0.08))
    top = float(centre[2] + above)
    if kind == "post":
        width = depth = float(rng.uniform(0.04, 0.08))
    else:
        width = float(rng.uniform(0.04, 0.40))
        depth = WALL if kind == "wall" else float(rng.uniform(0.06, 0.12))
    height = max(top - table, 0.01)
    box = Box([centre[0], centre[1], table + height / 2], [depth, width, height], yaw=yaw, name=kind)
    return Placement(box, kind, fraction, above, width, int(seed))


def passable(robot, grasp, release, collisions, bounds, plan_time: float = 60.0, planner: str = "RRTConnect") -> bool:
    """Whether OMPL finds, in a long search of ``plan_time`` seconds, a joint-space path from the
    posture ``grasp`` to ``release`` (n_joints,) that keeps every Collisions' margin for the arm and
    the object it holds (:func:`pbdqp.planning.detour.plan_path` at the held object's first step,
    the detour's validity checker): the label of a placement (a way round exists)."""
    from ..planning.detour import plan_path

    held = [c.held.window[0] for c in collisions if c.held is not None and c.held.window is not None]
    return plan_path(robot, grasp, release, collisions, bounds, planner, plan_time, step=held[0] if held else None) is not None


#: draws of a placement at most before :func:`across_transport` gives up
DRAWS = 50


def across_transport(skill, robot, scene: dict, held, free: list, rng: np.random.Generator, margin: float = 0.01,
                     kind: str | None = None, seed: int = 0):
    """(Placement, Collisions): an obstacle across the transport of the nominal motion ``free[0]``
    (the skill's reproductions without obstacles at the contexts to be run, the scene's centre
    first), with the Collisions that keep ``margin`` for the arm and ``held`` (a
    :class:`~pbdqp.geometry.held.HeldObject` with its window); drawn again (at most :data:`DRAWS`
    times) while the start, grasp, release or end posture of one of ``free`` keeps less than the
    margin + allowance + the planner's buffer (arm, and the held object at the grasp and release):
    the task stays possible at its ends, the obstacle stands in its way.

    Raises
    ------
    ValueError
        No such placement in :data:`DRAWS` draws.
    """
    from ..planning.detour import BUFFER

    first, stop = held.window

    def ends_clear(collisions):
        need = margin + collisions.allowance + BUFFER
        ends = np.array([rep.theta[[0, first, stop - 1, -1]] for rep in free]).reshape(-1, robot.n_joints)
        grip = np.array([rep.theta[[first, stop - 1]] for rep in free]).reshape(-1, robot.n_joints)
        return collisions.clearances(ends).min() >= need and collisions.held_clearances(grip, "spheres").min() >= need

    found = _drawn(robot, held, free, rng, margin, kind, seed, ACROSS, ends_clear)
    if found is None:
        raise ValueError(f"no placement across the transport keeps the task's ends clear in {DRAWS} draws")
    return found


def over_put_down(skill, robot, scene: dict, held, free: list, rng: np.random.Generator, margin: float = 0.01,
                  kind: str | None = None, seed: int = 0):
    """(Placement, Collisions): an obstacle drawn as :func:`across_transport` draws them but over the
    put-down end of the transport (:data:`PUT_DOWN` along it), kept only when the held object at the
    release posture of one of ``free`` keeps less than ``margin`` from it (its own shape, coal): the
    object cannot be put down there keeping the margin, the task cannot be done. Drawn again at
    most :data:`DRAWS` times.

    Raises
    ------
    ValueError
        No such placement in :data:`DRAWS` draws.
    """
    release = np.array([rep.theta[held.window[1] - 1] for rep in free])

    def put_down_blocked(collisions):
        return collisions.held_clearances(release).min() < margin

    found = _drawn(robot, held, free, rng, margin, kind, seed, PUT_DOWN, put_down_blocked)
    if found is None:
        raise ValueError(f"no placement over the put-down spot blocks it in {DRAWS} draws")
    return found


def _drawn(robot, held, free, rng, margin, kind, seed, along, keep):
    """The first of at most :data:`DRAWS` placements along the transport of ``free[0]`` whose
    Collisions (margin, ``held``) ``keep`` accepts, with them; None when none is."""
    from ..qp import Collisions

    path = transport(free[0].x, free[0].h, robot.hand_names.index(held.hand))
    table = float(path[0, 2] - held.size[-1] / 2)  # the object rests on the table at its grasp
    for _ in range(DRAWS):
        placement = place(path, table, rng, kind, seed, along)
        collisions = Collisions(robot, [placement.obstacle], margin=margin, held=held)
        if keep(collisions):
            return placement, collisions
    return None

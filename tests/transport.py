"""Obstacles placed across the Panda cube task's transport from its free reproduction, independently
of the controller: the hand's path between the grasp and the release, and boxes put on it."""

from functools import cache

import numpy as np

from learned import learned
from pbdqp import reproduce
from pbdqp.geometry import Box
from pbdqp.scenes import grasp_points


@cache
def transport():
    """(task, skill, robot, o, free, (grasp, release)): the Panda cube task, its free reproduction
    at the centre (the robot's limits, no obstacle in reach) and the steps its hand closes and opens.

    The free reproduction is the one of the controller that meets the obstacles placed across it: a
    controller with :class:`pbdqp.qp.Collisions` only damps the undemonstrated directions
    (``homing=0``, :func:`pbdqp.qp.space.homing_of`). The placements below were drawn on that path;
    the default controller's path (homing 1) differs from it by at most 1.4 mm, and placed on it
    three of the placements turn (measured 2026-12-24): these are the project's own placements,
    not a distribution."""
    task, skill = learned("panda_cube")
    robot = task.robot
    o = grasp_points(task.scene, task.scene["object"]["position"], robot)
    free = reproduce(skill, robot, o, homing=0.0)
    h = free.h[:, 0]
    grasp = int(np.argmax(h > 0.5))
    release = grasp + int(np.argmax(h[grasp:] < 0.5))
    return task, skill, robot, o, free, (grasp, release)


def wall(fraction: float, above: float, length: float, name: str = "wall") -> Box:
    """A 2 cm thick wall standing on the table across the hand's travel at ``fraction`` of the way
    from the grasp to the release, ``length`` m long across the travel, its top ``above`` m over
    the hand there."""
    _, _, _, _, free, (grasp, release) = transport()
    x = free.x[:, :3]
    k = grasp + int(round(fraction * (release - grasp)))
    travel = x[release, :2] - x[grasp, :2]
    across = int(abs(travel[0]) > abs(travel[1]))  # the wall's long side lies across the travel
    size = np.full(3, 0.02)
    size[across], size[2] = length, x[k, 2] + above
    return Box([x[k, 0], x[k, 1], size[2] / 2], size, name=name)


def box_on_path(fraction: float, side: float, name: str = "box") -> Box:
    """A cube of ``side`` m centred on the hand's path at ``fraction`` of the transport."""
    _, _, _, _, free, (grasp, release) = transport()
    k = grasp + int(round(fraction * (release - grasp)))
    return Box(free.x[k, :3], [side] * 3, name=name)

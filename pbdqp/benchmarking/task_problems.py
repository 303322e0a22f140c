"""The problem sets ``pbdqp solvers`` compares the backends on, built from task folders: for each
task its default controller's step problems from a start away from the learned one, the same steps
with a plane across the hand's path, and one whole-horizon QP per robot
(:mod:`pbdqp.benchmarking.qp_backends`)."""

from __future__ import annotations

import numpy as np

from ..control.prepared import DEFAULT_SPACE
from ..scenes.folders import nominal_frames, task_parameterized
from ..scenes.runs import grasp_point, obstacle_rows
from .qp_backends import HORIZON, HORIZON_REFERENCE, away_start, crossing_half_space, horizon_problems, step_problems


def task_problem_sets(tasks: dict, robot_of, away: float = 0.3, space: str = DEFAULT_SPACE) -> tuple[dict, str]:
    """(sets, description): name → [(state, problem, u*)] for every task of ``tasks`` (name → a
    loaded task with demonstrations), each learned with the defaults and its robot ``robot_of(task)``:

    - ``TASK``: every step of the default controller towards the scene's demonstrated object (its
      frames at their nominal poses), from a start ``away`` radians from the learned one in every
      joint (:func:`~pbdqp.benchmarking.qp_backends.away_start`), the scene's obstacles kept;
    - ``TASK+half-space``: the same with a plane across the first active hand's path that the
      motion meets (:func:`~pbdqp.benchmarking.qp_backends.crossing_half_space`);
    - ``TASK+horizon``, for the first task of each robot: the whole-horizon QP of
      :func:`pbdqp.optimize_trajectory` (:func:`~pbdqp.benchmarking.qp_backends.horizon_problems`).

    ``description`` says it in one sentence (the head of the comparison's report)."""
    from ..learning.model import learn

    sets, horizons = {}, {}
    for name, task in tasks.items():
        robot = robot_of(task)
        skill = learn(task.demos)
        centre = np.array(task.scene["object"]["position"], float)
        frames = nominal_frames(task.scene, centre) if task_parameterized(task.scene) else {}  # the scene's poses
        o, theta0, obstacles = grasp_point(task, robot, centre, frames), away_start(skill, robot, away), obstacle_rows(task, robot, skill=skill)
        sets[name] = step_problems(skill, robot, o, theta0=theta0, frames=frames or None, constraints=obstacles, space=space)
        hand = robot.hand_names.index(task.scene.get("active_hands", robot.hand_names)[0])
        plane = crossing_half_space(skill, robot, o, theta0, frames or None, hand)
        if plane is not None:  # the same steps with a plane across the hand's path that the motion meets
            sets[f"{name}+half-space"] = step_problems(skill, robot, o, theta0=theta0, frames=frames or None,
                                                       constraints=obstacles + [plane], space=space)
        urdf = robot.identity()["urdf_sha256"]
        if urdf not in horizons:  # one whole-horizon QP per robot (a dense backend may take its time limit on it)
            horizons[urdf] = name
            sets[name + HORIZON] = horizon_problems(skill, robot, o, theta0=theta0, frames=frames or None,
                                                    constraints=obstacles, space=space)
    steps = sum(len(v) for k, v in sets.items() if not k.endswith(HORIZON))
    what = (f"{steps} step problems of the default controller ({', '.join(tasks)}; {space} "
            f"space; start {away:g} rad away; each also with a plane across its hand's path "
            f"that the motion meets, 'TASK+half-space'; reference: the controller's daqp step) and the whole-horizon QP "
            f"of optimize_trajectory on {', '.join(horizons.values())} ('TASK+horizon'; reference: {HORIZON_REFERENCE[0]})")
    return sets, what

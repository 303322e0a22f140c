"""A task's reproductions at its contexts, each judged by the task's own scene: what ``pbdqp run``
does with a task folder, as library functions (the command line parses and prints around them).

:func:`run_contexts` reproduces a learned skill at every context (object position and task frames)
with the chosen controller, plans a detour where an obstacle blocks the learned motion
(:func:`pbdqp.planning.detour`), and returns per context the scene's evaluation
(:func:`pbdqp.scenes.evaluate.outcome`) with the clearance kept from the scene's obstacles.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..control.prepared import DEFAULT_SPACE
from .evaluate import outcome
from .folders import grasp_points


def grasp_point(task, robot, position, frames) -> np.ndarray:
    """The object's point for each hand (3 n_hands,) of a context: ``position`` (3,) metres and
    ``frames`` (the object's yaw from frames["object"]; {} for a scene without task frames)."""
    from ..learning.frames import yaw_of

    return grasp_points(task.scene, position, robot, yaw=yaw_of(frames["object"]) if frames else 0.0)


def obstacle_rows(task, robot, slide: bool = False, skill=None) -> list:
    """The constraint that keeps the robot clear of the scene's obstacles and of itself
    (:class:`pbdqp.qp.Collisions`; with ``slide``, the greedy step slides along an obstacle that
    holds it back), or [] for a scene without obstacles. Where the scene's ``[object]`` has a
    ``shape`` and a ``size``, the object is part of the robot while ``skill``'s gripper holds it
    (:func:`held_object`)."""
    from ..qp import Collisions

    held = held_object(task, robot, skill) if task.obstacles else None
    return [Collisions(robot, task.obstacles, slide=slide, held=held)] if task.obstacles else []


def held_object(task, robot, skill):
    """The scene's object as a :class:`pbdqp.geometry.held.HeldObject` held while ``skill``'s
    gripper command for its hand is closed (:func:`pbdqp.geometry.held.grasp_window`), or None: a
    scene whose ``[object]`` has no shape, no skill, or a hand that never closes."""
    from ..geometry.held import HeldObject, grasp_window

    held = HeldObject.from_scene(task.scene)
    if held is None or skill is None:
        return None
    if held.hand not in robot.hand_names:
        raise ValueError(f"scene {task.scene.get('name')!r}: the object's hand {held.hand!r} is not one of {robot.hand_names}")
    window = grasp_window(skill.hand_commands(), robot.hand_names.index(held.hand))
    return None if window is None else held.during(window)


def _quiet(text: str) -> None:
    """The default ``say``: nothing."""


def run_contexts(skill, robot, task, contexts, *, solver: str = "auto", space: str = DEFAULT_SPACE, limits: bool = True,
                 phase: bool = True, engine: str = "auto", obstacles: bool = True, slide: bool = False, detour: bool = True,
                 say=_quiet) -> tuple[list, list]:
    """Reproduce ``skill`` at every context of ``contexts`` [(position (3,), frames)] and judge each
    by the task's scene.

    Parameters
    ----------
    solver, space, limits, phase, engine : as :func:`pbdqp.reproduce`
    obstacles : bool, keep clear of the scene's obstacles (:func:`obstacle_rows`)
    slide : bool, the greedy step slides along an obstacle that holds it back
    detour : bool, plan a detour where an obstacle blocks the learned motion
    say : callable(str), told what happens (an unreachable object, a detour planned); default silent

    Returns
    -------
    (results, reproductions): per context the dict of :func:`pbdqp.scenes.evaluate.outcome` with
    ``object_position`` (metres), ``clearance`` (metres) where the scene has obstacles (and
    ``held_clearance``, the held object's, where its ``[object]`` has a shape, and
    ``put_down_clearance``, the arm's from it after its release where it ``rests``: reproduced
    once more clear of it where it was put down), ``detour``
    where one was tried, ``object_yaw`` and ``frames`` for a task-parameterized scene; and the
    :class:`pbdqp.Reproduction` of each.
    """
    from ..control.reproduction import reproduce
    from ..errors import DivergenceWarning, ExtrapolationWarning
    from ..learning.frames import yaw_of
    from ..qp import Collisions

    results, reps = [], []
    collisions = obstacle_rows(task, robot, slide, skill) if obstacles else []
    judge = (collisions[0] if collisions else Collisions(robot, task.obstacles, held=held_object(task, robot, skill))) \
        if task.obstacles else None
    for p, frames in contexts:
        yaw = yaw_of(frames["object"]) if frames else 0.0
        o = grasp_point(task, robot, p, frames)
        far = robot.unreachable(o)
        if far:
            say(f"warning: the object at ({', '.join(f'{v:g}' for v in p)}) is out of reach: {far[0]}")
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="unreachable object", category=UserWarning)  # said above, once
            warnings.filterwarnings("ignore", category=ExtrapolationWarning)  # the results' "extrapolation"
            warnings.filterwarnings("ignore", category=DivergenceWarning)  # the results' "reached" and "diverged"
            where = ", ".join(f"{v:g}" for v in p)

            def reproduced(constraints):
                rep = reproduce(skill, robot, o, solver=solver, space=space, limits=limits, frames=frames or None,
                                constraints=constraints, phase=phase, engine=engine)
                went = None
                if rep.blocked is not None and detour:
                    went = planned_detour(skill, robot, o, constraints, rep, limits=limits, frames=frames, space=space,
                                          where=where, say=say)
                    rep = went if went.stats["detour"]["planned"] else rep
                return rep, went

            rep, went = reproduced(collisions)
            put = [c.put_down(rep) if c.held is not None and c.held.rests and c.held.held_along(rep.phase).any() else c
                   for c in collisions]
            if any(c.put_down_obstacle is not None for c in put):  # the object stays where it was put down: again, clear of it
                rep, went = reproduced(put)
        res = outcome(rep, task.scene, robot)
        if went is not None:
            res["detour"] = detour_summary(went.stats["detour"])
        if judge is not None:  # the clearance the motion kept from the scene's obstacles (coal, the URDF's collision meshes)
            clear = judge.clearances(rep.theta, geometry="meshes")
            worst = np.unravel_index(np.argmin(clear), clear.shape)
            res["clearance"] = float(clear[worst])
            res["clearance_pair"] = judge.pair_names()[worst[1]]
            res["obstacles_avoided"] = bool(collisions)
            if judge.held is not None:  # and the held object's, on its own shape, at the steps it is held
                on = judge.held.held_along(rep.phase)
                carried = judge.held_clearances(rep.theta[on]) if on.any() else np.full((1, len(judge.obstacles)), np.inf)
                worst = np.unravel_index(np.argmin(carried), carried.shape)
                res["held_clearance"] = float(carried[worst])
                res["held_clearance_pair"] = f"{judge.held.name} – {judge.obstacles[worst[1]].name}"
        for c in put:
            if c.put_down_obstacle is not None:  # and the arm's from where the object was put down, after its release
                after = c.active_pairs(rep.phase)[:, len(c.obstacle_pairs) + len(c.held_pairs):].any(axis=1)
                res["put_down_clearance"] = float(c.put_down_clearances(rep.theta[after]).min(initial=np.inf))
        res["object_position"] = [float(v) for v in p]
        if frames:
            res["object_yaw"] = yaw
            res["frames"] = {name: {"position": T[:3, 3].tolist(), "yaw": yaw_of(T)} for name, T in frames.items() if name != "object"}
        results.append(res)
        reps.append(rep)
    return results, reps


def planned_detour(skill, robot, o, collisions, greedy, *, limits: bool, frames, space: str, where: str, say=_quiet):
    """The reproduction around what blocked ``greedy`` (:func:`pbdqp.planning.detour`): the detour's
    reproduction, or ``greedy`` with stats["detour"] saying why none was planned; ``say`` is told."""
    from ..control.blocking import sentence
    from ..planning import detour

    note = "" if space == "joint" else " (in the joint space: a detour leaves the latent one)"
    say(f"({where}): {sentence(greedy.blocked)}; planning a detour{note} ...")
    try:
        went = detour(skill, robot, o, collisions, limits=limits, frames=frames or None)
    except ImportError as exc:  # no OMPL on this platform: the blocked motion, said
        say(f"({where}): no detour: {exc}")
        greedy.stats["detour"] = {"planned": False, "why": str(exc)}
        return greedy
    d = went.stats["detour"]
    if d is None:  # detour's own greedy reproduction was not blocked (another solver or space than the run's)
        went.stats["detour"] = d = {"planned": False, "why": "the default greedy reproduction was not blocked"}
    if d["planned"]:
        say(f"({where}): detour planned by {d['planner']} in {d['plan_time']:.2f} s (steps "
            f"{', '.join(f'{a}–{b}' for a, b in d['stretches'])}), refined in {d['refine_time']:.2f} s: "
            f"{'reached' if went.reached else 'not reached'}")
    else:
        say(f"({where}): no detour: {d['why']}")
    return went


def detour_summary(d: dict) -> dict:
    """results.json's "detour" of one context: what was planned and what blocked the greedy motion."""
    from ..control.blocking import sentence

    out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items() if k != "blocked"}
    if d.get("blocked"):
        out["greedy_blocked"] = sentence(d["blocked"])
    return out

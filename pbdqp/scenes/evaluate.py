"""Task-level outcome of a reproduction: did the hands reach the object, where did the object end up."""

from __future__ import annotations

import numpy as np

from ..kinematics import so3


def closed_interval(h: np.ndarray) -> tuple[int, int] | None:
    """(first closed step, first open step after it or T − 1) of one hand's command h (T,), or None."""
    closed = np.flatnonzero(h > 0.5)
    if closed.size == 0:
        return None
    start = int(closed[0])
    after = np.flatnonzero(h[start:] <= 0.5)
    stop = start + int(after[0]) if after.size else len(h) - 1
    return start, stop


#: Default distance (metres) within which a closing hand takes hold of the object.
GRASP_TOLERANCE = 0.01


def grasped(rep, hand: int, tolerance: float = GRASP_TOLERANCE) -> bool:
    """Whether ``hand`` closes within ``tolerance`` (metres) of its object point."""
    interval = closed_interval(rep.h[:, hand])
    if interval is None:
        return False
    o = rep.object_position[3 * hand: 3 * hand + 3]
    return bool(np.linalg.norm(rep.x[interval[0], 3 * hand: 3 * hand + 3] - o) <= tolerance)


def object_path(rep, hand: int, tolerance: float = GRASP_TOLERANCE) -> np.ndarray:
    """Position (T, 3) of the object point of ``hand``: at rest until the hand closes on it, then
    moving with the hand until it opens, then at rest again. A hand that closes farther than
    ``tolerance`` (metres) from the object does not hold it: the object stays where it is."""
    o = rep.object_position[3 * hand: 3 * hand + 3]
    T = len(rep.t)
    path = np.tile(o, (T, 1))
    if not grasped(rep, hand, tolerance):
        return path
    start, stop = closed_interval(rep.h[:, hand])
    xh = rep.x[:, 3 * hand: 3 * hand + 3]
    moved = xh[start:stop + 1] - xh[start]
    path[start:stop + 1] = o + moved
    path[stop + 1:] = o + moved[-1]
    return path


def goal_point(scene: dict, o, hand: str, frames=None) -> np.ndarray:
    """Where the object point of ``hand`` should end (3,), metres: the scene's ``[goal] position``
    in its ``frame``: relative to that point's start o (3,) and turned with the object (its pose
    ``frames["object"]``, when given) for ``"object"``; in frame NAME's pose ``frames[NAME]`` for
    a declared frame; else in the world plus the hand's grasp offset."""
    goal = scene["goal"]
    target = np.array(goal["position"], float)
    frame = goal.get("frame", "world")
    frames = frames or {}
    if frame == "object":
        R = np.asarray(frames["object"])[:3, :3] if "object" in frames else np.eye(3)
        return np.asarray(o, float) + R @ target
    if frame != "world":
        if frame not in frames:
            raise ValueError(f"the goal is in frame {frame!r}: its pose is needed (frames={sorted(frames)})")
        T = np.asarray(frames[frame], float)
        return T[:3, 3] + T[:3, :3] @ target
    return target + np.array(scene["object"].get("offsets", {}).get(hand, [0, 0, 0]), float)


def grasp_rotation(scene: dict, hand: str, frames=None) -> np.ndarray | None:
    """The orientation (3, 3) world ← hand the scene asks of ``hand`` when it first closes: the last
    keyframe ``rotation`` up to its first closed keyframe, in that keyframe's frame (turned with the
    object's pose ``frames["object"]`` for ``"object"``); None when no such keyframe gives one."""
    frames = frames or {}
    chosen = None
    for kf in sorted((k for k in scene.get("keyframes", []) if k["hand"] == hand), key=lambda k: float(k["time"])):
        if "rotation" in kf:
            chosen = kf
        if kf.get("closed", False):
            break
    if chosen is None:
        return None
    frame = chosen.get("frame", "object")
    R_frame = np.eye(3) if frame == "world" or frame not in frames else np.asarray(frames[frame], float)[:3, :3]
    return R_frame @ so3.exp(np.asarray(chosen["rotation"], float))


def outcome(rep, scene: dict, robot) -> dict:
    """The per-position results of a reproduction (plain floats and lists, JSON-ready).

    Keys: object_position, reachable (False when a grasp point lies beyond the robot's reach),
    H_mean, grasp_distance (per active hand, metres, at the step the hand closes), grasp_reached (None
    when no active hand closes),
    object_moved (per active hand: did it close within the grasp tolerance, so that the object
    followed it), object_final, goal_distance (metres), goal_reached, limits_respected (every
    posture within the URDF's position limits and every step within its velocity limits); from the
    reproduction's own judgement (:mod:`pbdqp.control.outcome`): reached (every moment the
    demonstrations agree on met: the grasp's closing, the release, via-points, the end), moments
    (each with its relation, kind, step, time, error and tolerance), missed (None, or the sentence
    of the moments missed), final_error, extrapolated and extrapolation (what of the
    context lies outside the demonstrated ones), diverged (None, or why it was flagged).
    With ``[goal] of = "hand"`` (a reach) object_final is the hand's last position and
    goal_distance its distance from the goal.
    The grasp tolerance is the scene's ``[goal] grasp_tolerance`` (default: its ``tolerance``).
    For hands held in orientation whose keyframes give one (:func:`grasp_rotation`) also
    grasp_angle (per such hand, degrees: the hand's turn away from it at the grasp step).
    """
    active = [robot.hand_names.index(h) for h in scene.get("active_hands", robot.hand_names)]
    goal = scene["goal"]
    tol = float(goal.get("tolerance", 0.01))
    grasp_tol = float(goal.get("grasp_tolerance", tol))
    grasp, finals, goal_d, moved, angles = {}, {}, {}, {}, {}
    for k in active:
        name = robot.hand_names[k]
        o = rep.object_position[3 * k: 3 * k + 3]
        interval = closed_interval(rep.h[:, k])
        if interval is None:
            grasp[name] = None
        else:
            grasp[name] = float(np.linalg.norm(rep.x[interval[0], 3 * k: 3 * k + 3] - o))
        moved[name] = grasped(rep, k, grasp_tol)
        # [goal] of = "hand": the goal is where the hand itself ends (a reach), not where it puts the object
        final = rep.x[-1, 3 * k: 3 * k + 3] if goal.get("of") == "hand" else object_path(rep, k, grasp_tol)[-1]
        finals[name] = final.tolist()
        goal_d[name] = float(np.linalg.norm(final - goal_point(scene, o, name, rep.frames)))
        wanted = grasp_rotation(scene, name, rep.frames) if name in robot.orientation else None
        if wanted is not None and interval is not None:
            held = robot.orientations(rep.x[interval[0]])[robot.orientation.index(name)]
            angles[name] = float(np.degrees(so3.angle(held, wanted)))
    speed = np.abs(np.diff(rep.theta, axis=0)) / np.diff(rep.t)[:, None]
    inside = bool(np.all(rep.theta >= robot.lower - 1e-9) and np.all(rep.theta <= robot.upper + 1e-9)
                  and np.all(speed <= robot.max_velocity * (1 + 1e-6)))
    return {
        "object_position": (rep.object_position[:3].tolist() if np.allclose(rep.object_position, np.tile(rep.object_position[:3], robot.n_hands))
                            else rep.object_position.tolist()),
        "reachable": not robot.unreachable(rep.object_position),
        "H_mean": rep.H_mean,
        "grasp_distance": grasp,
        # None: no active hand closes (a reach), so there is no grasp to meet
        "grasp_reached": None if all(d is None for d in grasp.values()) else all(d is not None and d <= tol for d in grasp.values()),
        "object_moved": moved,
        "object_final": finals,
        "goal_distance": goal_d,
        "goal_reached": all(d <= tol for d in goal_d.values()),
        "limits_respected": inside,
        "reached": rep.reached,
        "moments": rep.moments,
        "missed": rep.missed,
        "final_error": rep.final_error,
        "extrapolated": rep.extrapolated,
        "extrapolation": rep.extrapolation,
        "diverged": rep.diverged,
        "blocked": getattr(rep, "blocked", None),  # the obstacle that stopped it (pbdqp.control.blocking)
        "finished": bool(getattr(rep, "finished", True)),
        "delay": float(getattr(rep, "delay", 0.0)),  # seconds the phase waited for the arm
        "phase": None if getattr(rep, "phase", None) is None else [round(float(s), 4) for s in rep.phase],
        **({"grasp_angle": angles} if angles else {}),
    }

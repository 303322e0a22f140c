"""A generated distribution of task scenes: robots, task kinds and teachers nobody tuned on.

The shipped scenes (``tasks/``) are examples; a rule or a constant of the controller is judged on
scenes drawn from this distribution. :func:`generate` draws one scene (the same dictionary a
``scene.toml`` parses to) from a seed: the robot (HOAP-2, the Franka Panda, a UR5, Baxter's two
arms, iCub's torso and arms), the task kind (a one-handed pick and place, a two-handed lift, a
reach to a target), whether the hand is held in orientation, whether the task has task frames (an
object that turns, or a goal frame placed anew in each demonstration), the teacher's posture
spread (0.05–0.5 rad per joint, on every joint or on half of them: demonstrations that agree in
joint space, and ones that agree only at the hands), the keyframe timing and its jitter, the
object's spread, 5–12 demonstrations and the encoder noise. :func:`teach_scene` teaches it with
the synthetic teacher (:func:`pbdqp.scenes.teach`) and redraws, from the same seed, a scene whose
keyframes the robot cannot reach; :func:`draw_positions` draws reproduction contexts inside and
outside the demonstrated spread; :func:`far_start` a start posture 0.3 rad away; :func:`succeeded`
reads the scene's own evaluation (:func:`pbdqp.scenes.outcome`).

Everything is deterministic for a seed. The robots other than HOAP-2 come from the
``example-robot-data`` package (``pip install "pbdqp[robots]"``).

Where the objects lie is given per robot (:data:`ROBOTS`: a point per hand in front of it, a
length scale); everything else (keyframes, goal, spreads) is drawn in units of that scale, so one
rule serves a 0.2 m humanoid arm and a 1 m industrial arm.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..kinematics import so3
from .folders import draw_contexts, scene_robot

#: The task kinds :func:`generate` draws from.
KINDS = ("pick_place", "lift", "reach")

#: The horizontal distance from a pick and place's (or a lift's) object to its goal, in the robot's
#: length scale (:attr:`RobotKind.scale`): drawn uniformly in this range.
TRANSPORT = (0.6, 1.1)

#: The task-frame variants: none (the paper's y = x − o), the object turned about the vertical
#: (``[object] yaw_spread``), a goal frame placed anew in every demonstration (``[frames.goal]``).
FRAME_KINDS = ("none", "yaw", "goal")

_EXAMPLE = "package://example-robot-data/robots/"
_ICUB_ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_prosup", "wrist_pitch", "wrist_yaw")


@dataclass(frozen=True)
class RobotKind:
    """One robot of the distribution.

    Attributes
    ----------
    name : str
    robot : dict or None
        the scene's ``[robot]`` table (None: HOAP-2, the default robot)
    centres : dict
        hand name → (3,) where a one-handed task's object lies, metres, in the robot's base frame
    lift : tuple or None
        (centre (3,), half-width) of a two-handed lift's object, metres; None for one arm
    scale : float
        metres: the length unit of the drawn spreads and distances (about a fifth of the arm)
    orientation : bool
        whether the hands can be held in orientation (six or more joints per arm)
    """

    name: str
    robot: dict | None
    centres: dict
    lift: tuple | None
    scale: float
    orientation: bool = True
    hands: tuple = field(default=())

    def active(self, rng) -> list[str]:
        """The hand a one-handed task uses (drawn among the robot's hands)."""
        names = list(self.centres)
        return [names[int(rng.integers(len(names)))]]


#: The robots of the distribution, by name.
ROBOTS = {
    "hoap2": RobotKind(
        "hoap2", None,
        centres={"r_hand": (0.12, -0.08, -0.05), "l_hand": (0.12, 0.08, -0.05)},
        lift=((0.09, 0.0, -0.05), 0.028), scale=0.035, orientation=False),
    "panda": RobotKind(
        "panda",
        {"urdf": _EXAMPLE + "panda_description/urdf/panda.urdf",
         "joints": [f"panda_joint{i}" for i in range(1, 8)], "hands": ["panda_hand_tcp"],
         "rest": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]},
        centres={"panda_hand_tcp": (0.50, 0.0, 0.15)}, lift=None, scale=0.10),
    "ur5": RobotKind(
        "ur5",
        {"urdf": _EXAMPLE + "ur_description/urdf/ur5_joint_limited_robot.urdf",
         "joints": ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
                    "wrist_3_joint"],
         "hands": ["tool0"], "rest": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]},
        centres={"tool0": (0.45, 0.10, 0.30)}, lift=None, scale=0.10),
    "baxter": RobotKind(
        "baxter",
        {"urdf": _EXAMPLE + "baxter_description/urdf/baxter.urdf",
         "joints": [f"{s}_{j}" for s in ("right", "left") for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")],
         "hands": ["right_gripper", "left_gripper"],
         "rest": [0.3, -0.55, 0.0, 1.2, 0.0, 0.9, 0.0, -0.3, -0.55, 0.0, 1.2, 0.0, 0.9, 0.0]},
        centres={"right_gripper": (0.75, -0.25, 0.05), "left_gripper": (0.75, 0.25, 0.05)},
        lift=((0.80, 0.0, 0.0), 0.20), scale=0.10),
    "icub": RobotKind(
        "icub",
        {"urdf": _EXAMPLE + "icub_description/robots/icub_reduced.urdf",
         "joints": ["torso_pitch", "torso_roll", "torso_yaw"] + [f"{s}_{j}" for s in "rl" for j in _ICUB_ARM],
         "hands": ["r_hand", "l_hand"],
         "rest": [0.1, 0.0, 0.0] + [-0.6, 0.35, 0.0, 1.0, 0.0, 0.0, 0.0] * 2},
        # iCub's root frame has x backward and y to the right: the front is −x
        centres={"r_hand": (-0.25, 0.13, 0.02), "l_hand": (-0.25, -0.13, 0.02)},
        lift=((-0.24, 0.0, 0.02), 0.11), scale=0.035),
}


@dataclass
class GeneratedScene:
    """One drawn scene and what it was drawn with.

    Attributes
    ----------
    scene : dict
        the scene, as ``scene.toml`` parses it (``[robot]``, ``[object]``, ``[[keyframes]]``, ...)
    robot_kind : str
        the key of :data:`ROBOTS`
    kind : str
        one of :data:`KINDS`
    frames : str
        one of :data:`FRAME_KINDS`
    orientation : bool
        the hand is held in orientation
    posture_spread : float
        radians: the width of the teacher's preferred postures on the joints it varies
    seed : int
    """

    scene: dict
    robot_kind: str
    kind: str
    frames: str
    orientation: bool
    posture_spread: float
    seed: int

    @property
    def label(self) -> str:
        """A short description: robot, kind, frames, orientation, posture spread."""
        extra = ("" if self.frames == "none" else f", frames {self.frames}") + (", oriented" if self.orientation else "")
        return f"{self.robot_kind} {self.kind}{extra}, posture ±{self.posture_spread / 2:.2f} rad"

    def robot(self):
        """The scene's robot (:func:`pbdqp.scenes.folders.scene_robot`)."""
        return scene_robot(self.scene, ".")


def _horizontal(rng) -> np.ndarray:
    a = rng.uniform(0, 2 * np.pi)
    return np.array([np.cos(a), np.sin(a), 0.0])


def _keyframe(hand, time, frame, position, closed, rotation=None) -> dict:
    kf = {"hand": hand, "time": round(float(time), 4), "frame": frame,
          "position": [round(float(v), 5) for v in position], "closed": bool(closed)}
    if rotation is not None:
        kf["rotation"] = [float(v) for v in rotation]
    return kf


def _posture_table(robot, centre_posture, spread, joints) -> dict:
    out = {}
    for i in joints:
        lo = max(centre_posture[i] - spread / 2, robot.lower[i])
        hi = min(centre_posture[i] + spread / 2, robot.upper[i])
        out[robot.joint_names[i]] = [round(float(lo), 4), round(float(hi), 4)]
    return out


def generate(seed: int, robot: str | None = None, kind: str | None = None, frames: str | None = None,
             orientation: bool | None = None, posture_spread: float | None = None,
             transport: tuple[float, float] = TRANSPORT) -> GeneratedScene:
    """Draw one scene of the distribution (deterministic for ``seed``).

    Parameters
    ----------
    seed : int
    robot : key of :data:`ROBOTS`, or None to draw it
    kind : one of :data:`KINDS` (a lift needs a two-handed robot), or None to draw it
    frames : one of :data:`FRAME_KINDS`, or None to draw it ("none" half of the time)
    orientation : hold the hand in orientation (one-handed tasks on arms of six or more joints), or
        None to draw it
    posture_spread : radians, the width of the teacher's preferred postures (default: drawn
        log-uniformly in [0.05, 0.5])
    transport : (low, high), the horizontal distance from the object to the goal of a pick and
        place or a lift, in the robot's length scale (default :data:`TRANSPORT`; the obstacle
        distribution of :mod:`pbdqp.scenes.placements` asks for a longer one)

    Returns
    -------
    GeneratedScene

    Raises
    ------
    ValueError
        An unknown robot, kind or frame kind, a lift on a one-armed robot, or orientation asked of
        HOAP-2's four-joint arms.
    """
    rng = np.random.default_rng([int(seed), 0x5CE7E])
    names = list(ROBOTS)
    if robot is None:
        robot = names[int(rng.integers(len(names)))]
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; known: {', '.join(names)}")
    spec = ROBOTS[robot]
    kinds = [k for k in KINDS if k != "lift" or spec.lift is not None]
    if kind is None:
        kind = kinds[int(rng.integers(len(kinds)))]
    if kind not in KINDS:
        raise ValueError(f"unknown task kind {kind!r}; known: {', '.join(KINDS)}")
    if kind == "lift" and spec.lift is None:
        raise ValueError(f"a two-handed lift needs two arms; {robot!r} has one")
    if frames is None:
        frames = "none" if rng.uniform() < 0.5 or kind == "lift" else ("yaw", "goal")[int(rng.integers(2))]
    if frames not in FRAME_KINDS:
        raise ValueError(f"unknown frame kind {frames!r}; known: {', '.join(FRAME_KINDS)}")
    can_orient = spec.orientation and kind != "lift"
    if orientation is None:
        orientation = bool(can_orient and rng.uniform() < 0.4)
    if orientation and not can_orient:
        raise ValueError(f"{robot!r} {kind}: a hand held in orientation needs a one-handed task on an arm of six or more joints")
    if posture_spread is None:
        posture_spread = float(np.exp(rng.uniform(np.log(0.05), np.log(0.5))))
    s = spec.scale
    table = None if spec.robot is None else {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in spec.robot.items()}
    scene = {"name": f"generated_{robot}_{kind}_{seed}", "description": f"generated {kind} of {robot} (seed {seed})",
             "seed": int(rng.integers(2 ** 31)), "n_demos": int(rng.integers(5, 13)),
             "duration": round(float(rng.uniform(3.0, 5.0)), 3)}
    if table is not None:
        scene["robot"] = table
    R = scene_robot(scene, ".")  # the robot, to place the teacher's postures within its limits
    if orientation:
        active = spec.active(rng)
        table["orientation"] = list(active)
        R = scene_robot(scene, ".")
    elif kind == "lift":
        active = list(spec.centres)
    else:
        active = spec.active(rng)
    scene["active_hands"] = active

    # the object: where it lies, its spread, the grasp offsets of a lift
    if kind == "lift":
        centre, half = np.array(spec.lift[0], float), spec.lift[1]
        lateral = np.array(spec.centres[active[1]], float) - np.array(spec.centres[active[0]], float)
        lateral[2] = 0.0
        lateral /= np.linalg.norm(lateral)
        width = half * rng.uniform(0.85, 1.0)
        offsets = {active[0]: (-width * lateral).round(5).tolist(), active[1]: (width * lateral).round(5).tolist()}
    else:
        centre = np.array(spec.centres[active[0]], float)
        offsets = {}
    centre = centre + s * np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-0.6, 0.2)])
    spread_xy = s * rng.uniform(0.2, 0.6)
    obj = {"position": centre.round(5).tolist(), "spread": [round(spread_xy, 5), round(spread_xy * rng.uniform(0.6, 1.0), 5), 0.0]}
    if offsets:
        obj["offsets"] = offsets
    if frames == "yaw":
        obj["yaw_spread"] = round(float(rng.uniform(0.3, 0.8)), 4)
    scene["object"] = obj
    scene["start"] = {"spread": [round(0.3 * s, 5), round(0.3 * s, 5), round(0.2 * s, 5)]}

    # the teacher: preferred postures around the one that puts the hands at the object
    centre_posture = _centre_posture(R, scene, centre)
    varied = np.arange(R.n_joints) if rng.uniform() < 0.5 else np.sort(rng.permutation(R.n_joints)[: max(1, R.n_joints // 2)])
    scene["teacher"] = {"posture": _posture_table(R, centre_posture, posture_spread, varied),
                        "time_jitter": round(float(rng.uniform(0.0, 0.04)), 4),
                        "warp": round(float(rng.uniform(0.2, 0.6)), 4),
                        "duration_spread": round(float(rng.uniform(0.05, 0.2)), 4),
                        "encoder_noise": float(np.exp(rng.uniform(np.log(5e-5), np.log(3e-4))))}

    # the keyframes
    t_approach = rng.uniform(0.25, 0.35)
    t_grasp = t_approach + rng.uniform(0.1, 0.17)
    t_hold = t_grasp + rng.uniform(0.04, 0.08)
    t_goal = rng.uniform(0.82, 0.92)
    above = np.array([0.0, 0.0, s * rng.uniform(0.3, 0.6)]) + s * 0.2 * _horizontal(rng)
    rotation = None
    if orientation:
        k = R.hand_names.index(active[0])
        rotation = so3.log(R.hand_poses(np.clip(centre_posture, R.lower, R.upper))[1][k])
    keyframes = []
    if kind == "reach":
        via = rng.uniform() < 0.5
        for hand in active:
            if via:
                keyframes.append(_keyframe(hand, t_grasp, "object", above, False, rotation))
            keyframes.append(_keyframe(hand, t_goal, "object", [0.0, 0.0, 0.0], False, rotation if not via else None))
        scene["goal"] = {"frame": "object", "position": [0.0, 0.0, 0.0], "of": "hand", "tolerance": 0.01}
    else:
        lift = kind == "lift"
        move = s * rng.uniform(*transport) * _horizontal(rng) + np.array([0.0, 0.0, s * rng.uniform(0.3, 0.8 if not lift else 1.0)])
        goal = centre + move
        for hand in active:
            off = np.array(offsets.get(hand, [0.0, 0.0, 0.0]))
            side = off / np.linalg.norm(off) if lift else np.zeros(3)
            approach = above * np.array([0.3, 0.3, 1.0]) + 0.5 * s * side if lift else above
            keyframes.append(_keyframe(hand, t_approach, "object", approach, False, rotation))
            keyframes.append(_keyframe(hand, t_grasp, "object", [0.0, 0.0, 0.0], True))
            keyframes.append(_keyframe(hand, t_hold, "object", [0.0, 0.0, 0.0], True))
            if frames == "goal":
                keyframes.append(_keyframe(hand, t_goal, "goal", off, True))
            else:
                keyframes.append(_keyframe(hand, t_goal, "world", goal + off, True))
            if kind == "pick_place":
                keyframes.append(_keyframe(hand, 1.0, "goal" if frames == "goal" else "world",
                                           off if frames == "goal" else goal + off, False))
        if frames == "goal":
            scene["frames"] = {"goal": {"position": goal.round(5).tolist(),
                                        "spread": [round(spread_xy, 5), round(spread_xy, 5), 0.0], "yaw_spread": 0.0}}
            scene["goal"] = {"frame": "goal", "position": [0.0, 0.0, 0.0], "tolerance": 0.01}
        else:
            scene["goal"] = {"frame": "world", "position": goal.round(5).tolist(), "tolerance": 0.01}
    scene["keyframes"] = keyframes
    return GeneratedScene(scene, robot, kind, frames, bool(orientation), float(posture_spread), int(seed))


def _centre_posture(robot, scene, centre) -> np.ndarray:
    """The posture (n_joints,) that puts the active hands at the object's centre (the others at
    rest), found by the teacher's inverse kinematics from the rest posture: the middle of the
    teacher's preferred postures."""
    from .folders import grasp_points
    from .teacher import InverseKinematics

    target = robot.hands(robot.rest).copy()
    o = grasp_points(scene, centre, robot)
    for hand in scene["active_hands"]:
        k = robot.hand_names.index(hand)
        target[3 * k: 3 * k + 3] = o[3 * k: 3 * k + 3]
    theta, _ = InverseKinematics(robot).solve(robot.rest.copy(), target, robot.rest.copy())
    return theta


#: How many times :func:`teach_scene` redraws a scene the robot cannot demonstrate.
REDRAWS = 20


def teach_scene(seed: int, progress: bool = False, **kwargs):
    """Draw a scene (:func:`generate`) and teach it; redraw (seed, then sub-seeds of it) while the
    robot cannot reach its keyframes. Returns (GeneratedScene, robot, DemoSet).

    Raises
    ------
    ValueError
        No scene the robot can demonstrate in :data:`REDRAWS` draws.
    """
    from .teacher import teach

    last = None
    for attempt in range(REDRAWS):
        sub = int(seed) if attempt == 0 else int(np.random.default_rng([int(seed), attempt]).integers(2 ** 31))
        gen = generate(sub, **kwargs)
        gen.seed = int(seed)
        robot = gen.robot()
        try:
            return gen, robot, teach(gen.scene, robot, progress=progress)
        except ValueError as exc:  # a keyframe out of reach: draw again
            last = exc
    raise ValueError(f"no demonstrable scene in {REDRAWS} draws from seed {seed}: {last}")


def draw_positions(gen: GeneratedScene, rng: np.random.Generator, n: int, where: str = "inside") -> list:
    """n reproduction contexts: (position (3,), frames dict) with frames {} for a scene without task
    frames (else the object's pose and every declared frame's).

    ``where`` = "inside": within 0.8 of the demonstrated spreads (:func:`pbdqp.scenes.folders.draw_contexts`);
    "outside": the object at 1.5–2.5 times its spread from the centre in a random horizontal
    direction (other frames inside theirs).
    """
    if where not in ("inside", "outside"):
        raise ValueError(f"where must be 'inside' or 'outside', got {where!r}")
    scene = gen.scene
    drawn = draw_contexts(scene, rng, n)
    if where == "inside":
        return [(p, f) for p, _, f in drawn]
    obj = scene["object"]
    centre, spread = np.array(obj["position"], float), np.array(obj["spread"], float)
    out = []
    for p, a, f in drawn:
        direction = _horizontal(rng)
        q = centre + rng.uniform(1.5, 2.5) * direction * spread
        if f:
            f = dict(f)
            f["object"] = f["object"].copy()
            f["object"][:3, 3] = q
        out.append((q, f))
    return out


def far_start(robot, theta0: np.ndarray, distance: float = 0.3) -> np.ndarray:
    """A start posture ``distance`` radians from ``theta0`` in every joint (alternating signs), kept
    0.05 rad inside the joint limits (where a limit is near, the step goes the other way)."""
    signs = np.where(np.arange(robot.n_joints) % 2 == 0, 1.0, -1.0)
    up = theta0 + distance * signs
    down = theta0 - distance * signs
    lo, hi = robot.lower + 0.05, robot.upper - 0.05
    chosen = np.where((up >= lo) & (up <= hi), up, down)
    return np.clip(chosen, lo, hi)


def succeeded(result: dict, scene: dict) -> bool:
    """Whether a reproduction did the scene's task, by its own evaluation
    (:func:`pbdqp.scenes.outcome`): every active hand within the tolerance of its object point when
    it closes (for a task whose hands close) and of its goal at the end."""
    closes = any(kf.get("closed", False) for kf in scene["keyframes"])
    return bool(result["goal_reached"] and (result["grasp_reached"] or not closes))

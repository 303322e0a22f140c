"""A synthetic kinesthetic teacher that stands in for the human demonstrator (the teaching of docs/concepts.md).

The teacher moves the robot's hands through scripted keyframes, relative to the object (approach,
grasp) or absolute (goal), along minimum-jerk segments, and records the joint angles that a
redundancy-resolving inverse kinematics produces, at 1 kHz, with encoder noise. Each demonstration
varies the object position, the start posture, the redundancy resolution (a preferred posture that
the null space is drawn to, so joint trajectories differ while the constrained hand paths do not),
the duration, the keyframe timing, and a smooth non-linear time warp. The recordings are resampled
to T steps by :meth:`DemoSet.from_recordings`, exactly as a user's own recordings would be.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from ..kinematics import compiled, so3
from ..learning.demos import DemoSet
from ..learning.frames import OBJECT, yaw_of, yaw_transform
from .folders import grasp_points, load, nominal_frames, scene_frames, task_parameterized

RATE = 1000.0  # Hz
ENCODER_NOISE = 1e-4  # rad, standard deviation


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ on s ∈ [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


def hand_targets(keyframes, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (L, 3) and closed state (L,) of one hand at normalised ``times`` from keyframes.

    keyframes : list of (time in [0, 1], position (3,), closed) sorted by time, the first at 0.
    Between two keyframes the hand follows a minimum-jerk segment; the closed state switches when
    a keyframe is reached.
    """
    kp = np.array([k[1] for k in keyframes])
    kc = np.array([k[2] for k in keyframes], dtype=float)
    seg, nxt, s = _segments([k[0] for k in keyframes], times)
    pos = kp[seg] + s[:, None] * (kp[nxt] - kp[seg])
    return pos, kc[seg]


def _segments(keyframe_times, times):
    """(segment, next keyframe, minimum-jerk progress s ∈ [0, 1]) of each of ``times``."""
    kt = np.asarray(keyframe_times, float)
    seg = np.clip(np.searchsorted(kt, times, side="right") - 1, 0, len(kt) - 1)
    nxt = np.clip(seg + 1, 0, len(kt) - 1)
    span = np.where(nxt > seg, kt[nxt] - kt[seg], 1.0)
    return seg, nxt, minimum_jerk((times - kt[seg]) / span)


def rotation_targets(keyframes, times: np.ndarray) -> np.ndarray:
    """Orientations (L, 3, 3) of one hand at normalised ``times`` from keyframes (time, rotation
    (3, 3) world ← hand) sorted by time, the first at 0: between two keyframes the hand turns about
    one fixed axis (R_a Exp(s Log(R_aᵀ R_b)), the geodesic) with the minimum-jerk progress s."""
    kR = np.array([k[1] for k in keyframes])
    seg, nxt, s = _segments([k[0] for k in keyframes], times)
    turn = so3.log(np.swapaxes(kR[seg], 1, 2) @ kR[nxt])
    return kR[seg] @ so3.exp(s[:, None] * turn)


def keyframe_rotation(scene: dict, kf: dict, robot) -> np.ndarray | None:
    """The rotation vector (3,) of a keyframe's ``rotation`` (radians, in the keyframe's frame), or
    None; a ValueError when it is malformed or its hand is not held in orientation."""
    if "rotation" not in kf:
        return None
    if kf["hand"] not in robot.orientation:
        raise ValueError(f"scene {scene.get('name')!r}: a keyframe of hand {kf['hand']!r} gives a rotation, but the robot "
                         f"holds {robot.orientation or 'no hand'} in orientation (add the hand to [robot] orientation)")
    r = np.asarray(kf["rotation"], dtype=float)
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise ValueError(f"scene {scene.get('name')!r}: a keyframe's rotation must be a rotation vector [rx, ry, rz] in "
                         f"radians, got {kf['rotation']!r}")
    return r


class InverseKinematics:
    """Damped least-squares differential IK of all hands with a null-space pull to a preferred posture."""

    def __init__(self, robot, damping: float = 1e-4, posture_gain: float = 0.05):
        self.robot = robot
        self.damping = damping
        self.posture_gain = posture_gain
        self.work = None
        if compiled.available():  # the compiled evaluator of the robot's tree (tested equal to pinocchio), into these arrays
            nt, nx = len(robot.tree.parent), robot.n_x
            self.work = (np.empty((nt, 3, 3)), np.empty((nt, 3)), np.empty(nx), np.empty((nx, robot.n_joints)),
                         np.empty((3, 3)), np.empty((3, 3)))

    def kinematics(self, theta):
        """(x (n_x,), J (n_x, n_joints)) at θ: the compiled evaluator (:func:`pbdqp.kinematics.compiled.hand_kinematics`)
        when numba imports, else pinocchio's (J is a work array, overwritten at the next call)."""
        if self.work is None:
            return self.robot.hands_and_jacobian_unchecked(theta)
        compiled.hand_kinematics(theta, *self.robot.tree.arrays(), *self.work)
        return self.work[2].copy(), self.work[3]

    def step(self, theta, target, preferred, gain: float = 1.0):
        """One damped least-squares step toward ``target`` with the null space pulled to ``preferred``:
        dθ = J⁺ e + (I − J⁺J) v with J⁺ = Jᵀ(JJᵀ + λI)⁻¹, e the gained error and v the posture pull,
        computed as J⁺(e − J v) + v (one solve of the hands' n_x × n_x system, no inverse and no
        null-space projector formed).

        Joints that would cross a limit are clamped there and removed from the step, which is then
        recomputed for the others (a clamping IK), so the hands keep tracking along the limits.
        """
        x, J = self.kinematics(theta)
        err = gain * (target - x)
        lo, hi = self.robot.lower, self.robot.upper
        pull = self.posture_gain * (preferred - theta)
        free = None  # every joint, until one is clamped
        for _ in range(len(theta)):
            Jf, v = (J, pull) if free is None else (J[:, free], pull[free])
            A = Jf @ Jf.T
            A.flat[::A.shape[0] + 1] += self.damping
            _, _, solved, info = lapack.dgesv(A, err - Jf @ v)  # LAPACK's LU solve itself (np.linalg.solve's, without its wrapper)
            if info != 0:  # a zero pivot: what np.linalg.solve raises (damping 0 and a singular J Jᵀ)
                raise np.linalg.LinAlgError("Singular matrix")
            move = Jf.T @ solved + v
            if free is None:
                dq = move
            else:
                dq = np.zeros(len(theta))
                dq[free] = move
            new = theta + dq
            over = (new < lo) | (new > hi)
            if free is not None:
                over &= free
            if not np.count_nonzero(over):  # (ndarray.any is a Python function: microseconds)
                break
            free = ~over if free is None else free & ~over
            clamped = np.minimum(np.maximum(new, lo), hi)  # np.clip's numbers, without its Python wrapper
            err = err - J[:, over] @ (clamped[over] - theta[over])
            theta = np.where(over, clamped, theta)
        return np.minimum(np.maximum(theta + (dq if free is None else np.where(free, dq, 0.0)), lo), hi), x

    def solve(self, theta, target, preferred, iterations: int = 300, tol: float = 1e-5):
        """Converge to ``target`` from ``theta``; returns (θ, residual norm in metres)."""
        for _ in range(iterations):
            theta, x = self.step(theta, target, preferred)
            if np.linalg.norm(target - x) < tol:
                break
        x = self.robot.hands(theta)
        return theta, float(np.linalg.norm(target - x))


def _warp(rng, strength: float):
    a = rng.uniform(-strength, strength)
    return lambda tau: tau + a * np.sin(2 * np.pi * tau) / (2 * np.pi)


def object_design(n: int, rng: np.random.Generator) -> np.ndarray:
    """Where an expert teacher puts the object in n demonstrations, in units of the scene's spread.

    The paper notes that an expert teacher "explores as much as possible the variations allowed by
    the task": the positions cover the spread evenly, one at the centre when n is odd and the others
    on a circle of radius 0.9 at equal angles (random phase), each with a small jitter. (n, 3), the
    third coordinate (height) uniform in [−1, 1].
    """
    k = n - (n % 2)
    phase = rng.uniform(0, 2 * np.pi)
    angles = phase + 2 * np.pi * np.arange(k) / max(k, 1)
    ring = 0.9 * np.column_stack([np.cos(angles), np.sin(angles)])
    points = ring if n % 2 == 0 else np.vstack([np.zeros((1, 2)), ring])
    points = points + rng.uniform(-0.1, 0.1, points.shape)
    return np.column_stack([points[rng.permutation(n)], rng.uniform(-1, 1, n)])


def demonstrate(scene: dict, robot, rng: np.random.Generator, object_position=None, rate: float = RATE, object_offset=None,
                object_yaw: float = 0.0, frames=None):
    """One demonstration of ``scene``.

    Returns (t (L,), theta (L, n_joints), h (L, n_hands), o (3 n_hands,), target (L, n_x)):
    the recording and the hand coordinates the teacher aimed at (positions, then the orientation
    coordinates of the hands held in orientation, :meth:`Robot.hands`).

    A keyframe's ``rotation`` (a rotation vector, radians, in the keyframe's frame) gives the
    orientation of a hand held in orientation; without it the hand keeps its previous target
    orientation, and it starts with the start posture's. Between keyframes it turns along the
    geodesic with the minimum-jerk profile, and the inverse kinematics tracks the full pose.

    The scene is the parsed task file (see ``tasks/*/scene.toml``). ``object_yaw`` (radians) turns
    the object about the vertical: its grasp offsets and the keyframes in its frame turn with it;
    ``frames`` gives the poses (4, 4) of the scene's other frames (default: their nominal poses),
    which the keyframes in them follow.
    """
    obj = scene["object"]
    centre = np.array(obj["position"], float)
    if object_position is None:
        unit = rng.uniform(-1, 1, 3) if object_offset is None else np.asarray(object_offset, float)
        centre = centre + unit * np.array(obj.get("spread", [0, 0, 0]), float)
    else:
        centre = np.asarray(object_position, float)

    hands = robot.hand_names
    o = grasp_points(scene, centre, robot, yaw=object_yaw)
    R_object = yaw_transform(centre, object_yaw)[:3, :3]
    poses = nominal_frames(scene)
    poses.update(frames or {})
    teacher = scene.get("teacher", {})
    duration = float(scene.get("duration", 4.0)) * (1 + rng.uniform(-1, 1) * teacher.get("duration_spread", 0.15))
    L = int(round(duration * rate)) + 1
    t = np.arange(L) / rate
    warp = _warp(rng, teacher.get("warp", 0.5))
    tau = warp(t / t[-1])
    starts = scene.get("start", {})
    start_spread = np.array(starts.get("spread", [0.0, 0.0, 0.0]), float)
    rest_hands = robot.hands(robot.rest)
    jitter = teacher.get("time_jitter", 0.03)
    targets, closed, checks, turns = [], [], [], {}
    for k, hand in enumerate(hands):
        # a hand without a [start] entry starts where the rest posture puts it
        start = np.array(starts.get(hand, rest_hands[3 * k: 3 * k + 3]), float) + rng.uniform(-1, 1, 3) * start_spread
        frames = [(0.0, start, False)]
        checks.append((k, hand, 0.0, 0.0, "start"))
        turn = turns[hand] = [] if hand in robot.orientation else None  # (time, world rotation or None)
        for kf in scene.get("keyframes", []):
            if kf["hand"] != hand:
                continue
            frame, position = kf.get("frame", "object"), np.array(kf["position"], float)
            if frame == OBJECT:  # relative to the hand's grasp point, turning with the object
                point, R_frame = o[3 * k: 3 * k + 3] + R_object @ position, R_object
            elif frame == "world":
                point, R_frame = position, np.eye(3)
            else:
                point, R_frame = poses[frame][:3, 3] + poses[frame][:3, :3] @ position, poses[frame][:3, :3]
            rotation = keyframe_rotation(scene, kf, robot)
            time = float(kf["time"]) + rng.uniform(-jitter, jitter)
            frames.append((min(max(time, frames[-1][0] + 0.02), 1.0), point, bool(kf.get("closed", False))))
            checks.append((k, hand, frames[-1][0], float(kf["time"]), "keyframe"))
            if turn is not None:
                turn.append((frames[-1][0], None if rotation is None else R_frame @ so3.exp(rotation)))
        if frames[-1][0] < 1.0:
            frames.append((1.0, frames[-1][1], frames[-1][2]))
        pos, cl = hand_targets(frames, tau)
        targets.append(pos)
        closed.append(cl)
    h = np.column_stack(closed)
    # redundancy resolution: a preferred posture per demonstration
    preferred = robot.rest.copy()
    pref = teacher.get("posture", {})
    for i, name in enumerate(robot.joint_names):
        if name in pref:
            lo, hi = pref[name]
            preferred[i] = rng.uniform(lo, hi)
    if robot.orientation:  # the start orientation is the start posture's; a keyframe without rotation keeps the last
        start_R = robot.hand_poses(np.clip(preferred, robot.lower, robot.upper))[1]
        turning = []
        for hand in robot.orientation:
            keys = [(0.0, start_R[hands.index(hand)])]
            for time, R in turns[hand]:
                keys.append((time, keys[-1][1] if R is None else R))
            if keys[-1][0] < 1.0:
                keys.append((1.0, keys[-1][1]))
            turning.append(rotation_targets(keys, tau))
        targets.append(robot.orientation_coordinates(np.stack(turning, axis=1)))  # (L, m, 3, 3) → (L, 3 m)
    target = np.concatenate(targets, axis=1)
    ik = InverseKinematics(robot)
    theta, _ = ik.solve(np.clip(preferred, robot.lower, robot.upper), target[0], preferred)
    thetas = np.empty((L, robot.n_joints))
    for i in range(L):
        for _ in range(2):
            theta, _ = ik.step(theta, target[i], preferred)
        thetas[i] = theta
    check_keyframes(robot, thetas, target, tau, checks, scene.get("name", "scene"))
    thetas += rng.normal(0.0, teacher.get("encoder_noise", ENCODER_NOISE), thetas.shape)
    return t, thetas, h, o, target


#: The largest distance (metres) the teacher's inverse kinematics may leave at a keyframe.
KEYFRAME_TOLERANCE = 0.005


#: The largest angle (degrees) it may leave at the orientation of a hand held in orientation.
KEYFRAME_TURN_TOLERANCE = 1.0


def check_keyframes(robot, thetas, target, tau, checks, scene_name: str) -> None:
    """Refuse a demonstration whose hand misses a keyframe (or its start) by more than
    :data:`KEYFRAME_TOLERANCE` (or, held in orientation, by more than :data:`KEYFRAME_TURN_TOLERANCE`
    in orientation): the scene asks for a pose the robot cannot reach.

    ``checks`` holds (hand index, hand name, warped time of the target, keyframe time in the scene, kind).
    """
    for k, hand, when, nominal, kind in checks:
        i = int(np.argmin(np.abs(tau - when)))
        x = robot.hands(thetas[i])
        residual = float(np.linalg.norm(x[3 * k: 3 * k + 3] - target[i, 3 * k: 3 * k + 3]))
        what = "the start position" if kind == "start" else f"the keyframe at time {nominal:g}"
        if residual > KEYFRAME_TOLERANCE:
            raise ValueError(f"{scene_name}: {what} of hand {hand!r} cannot be reached: the inverse kinematics "
                             f"stops {residual * 1000:.1f} mm from it (more than {KEYFRAME_TOLERANCE * 1000:g} mm); "
                             f"move it closer to the robot")
        if hand in robot.orientation:
            m = robot.orientation.index(hand)
            off = np.degrees(so3.angle(robot.orientations(x)[m], robot.orientations(target[i])[m]))
            if off > KEYFRAME_TURN_TOLERANCE:
                raise ValueError(f"{scene_name}: the orientation at {what} of hand {hand!r} cannot be reached: the inverse "
                                 f"kinematics stops {off:.1f}° from it (more than {KEYFRAME_TURN_TOLERANCE:g}°); "
                                 f"give a rotation the hand can take there")


def teach(scene: dict, robot, n: int | None = None, seed: int | None = None, T: int = 100, progress: bool = False) -> DemoSet:
    """n synthetic kinesthetic demonstrations of a scene, resampled to T steps (deterministic for a seed)."""
    n = int(scene.get("n_demos", 4) if n is None else n)
    seed = int(scene.get("seed", 0) if seed is None else seed)
    rng = np.random.default_rng(seed)
    recordings, objects = [], []
    design = object_design(n, rng)
    poses = frame_design(scene, n, rng, design) if task_parameterized(scene) else None
    iterator = range(n)
    if progress:
        from tqdm import tqdm
        iterator = tqdm(iterator, desc=f"teaching {scene.get('name', 'task')}", unit="demo")
    for k in iterator:
        if poses is None:
            t, theta, h, o, _ = demonstrate(scene, robot, rng, object_offset=design[k])
        else:
            T_object = poses[OBJECT][k]
            others = {name: T[k] for name, T in poses.items() if name != OBJECT}
            t, theta, h, o, _ = demonstrate(scene, robot, rng, object_position=T_object[:3, 3],
                                            object_yaw=yaw_of(T_object), frames=others)
        recordings.append((t, theta, h))
        objects.append(o)
    meta = {"task": scene.get("name", ""), "teacher": "pbdqp.teach", "seed": seed, "rate_hz": RATE}
    return DemoSet.from_recordings(recordings, np.array(objects), robot, T=T, meta=meta, frames=poses)


def frame_design(scene: dict, n: int, rng: np.random.Generator, object_units: np.ndarray) -> dict:
    """The task frames' poses (name → (n, 4, 4)) an expert teacher gives n demonstrations: the
    object at the scene's position plus ``object_units`` × its spread, turned by yaws spread evenly
    over ±yaw_spread / 2 (in random order, with a small jitter); each ``[frames.NAME]`` the same way
    with its own spreads, drawn independently of the object."""

    def yaws(spread):
        if spread <= 0:
            return np.zeros(n)
        units = rng.permutation(np.linspace(-1.0, 1.0, n)) + rng.uniform(-0.1, 0.1, n)
        return np.clip(units, -1.0, 1.0) * spread / 2

    obj = scene["object"]
    centres = np.array(obj["position"], float) + object_units * np.array(obj.get("spread", [0, 0, 0]), float)
    object_yaws = yaws(float(obj.get("yaw_spread", 0.0)))
    poses = {OBJECT: np.stack([yaw_transform(c, a) for c, a in zip(centres, object_yaws)])}
    for name, frame in scene_frames(scene).items():
        units = object_design(n, rng)
        frame_yaws = yaws(frame["yaw_spread"])
        poses[name] = np.stack([yaw_transform(frame["position"] + u * frame["spread"], a) for u, a in zip(units, frame_yaws)])
    return poses


def mirror_map(scene: dict, robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The left/right mirror (y → −y) of a scene's ``[mirror]`` table.

    ``[mirror.joints]`` maps every joint of θ to ``[mirror joint, sign]`` (mirrored θ_i = sign ×
    θ_partner), ``[mirror.hands]`` every hand to its mirror hand. Returns (joint permutation, joint
    signs, hand permutation).

    Raises
    ------
    ValueError
        No ``[mirror]`` table, or one that leaves out a joint or hand, names an unknown one, or is
        not its own inverse.
    """
    table = scene.get("mirror")
    if not table:
        raise ValueError(f"scene {scene.get('name')!r}: mirroring needs a [mirror] table: [mirror.joints] maps each "
                         "joint to [mirror joint, sign], [mirror.hands] each hand to its mirror hand")
    joints, hands = table.get("joints", {}), table.get("hands", {})
    missing = [j for j in robot.joint_names if j not in joints] + [h for h in robot.hand_names if h not in hands]
    if missing:
        raise ValueError(f"scene {scene.get('name')!r}: [mirror] leaves out {missing}")
    try:
        perm = np.array([robot.joint_names.index(joints[j][0]) for j in robot.joint_names])
        hand_perm = np.array([robot.hand_names.index(hands[h]) for h in robot.hand_names])
    except (ValueError, TypeError, IndexError):
        raise ValueError(f"scene {scene.get('name')!r}: [mirror] names a joint or hand the robot does not have, "
                         "or a joint entry is not [mirror joint, sign]") from None
    signs = np.array([float(joints[j][1]) for j in robot.joint_names])
    if not np.all(np.abs(signs) == 1) or np.any(perm[perm] != np.arange(len(perm))) or np.any(hand_perm[hand_perm] != np.arange(len(hand_perm))) \
            or np.any(signs[perm] != signs):
        raise ValueError(f"scene {scene.get('name')!r}: [mirror] must pair joints and hands both ways with signs ±1")
    return perm, signs, hand_perm


def mirror_demos(demos: DemoSet, robot, scene: dict) -> DemoSet:
    """The mirror image (y → −y, right ↔ left) of a DemoSet, by the scene's ``[mirror]`` table."""
    demos.check_robot(robot)
    if robot.orientation:
        raise ValueError("mirroring demonstrations of hands held in orientation is not supported (a mirror "
                         "turns a rotation into a reflection)")
    if demos.frames:
        raise ValueError("mirroring demonstrations with task frames is not supported (a mirror turns a frame "
                         "into a reflection, not a pose)")
    perm, signs, hands = mirror_map(scene, robot)
    cols = np.concatenate([np.arange(3 * k, 3 * k + 3) for k in hands])
    flip = np.tile([1.0, -1.0, 1.0], robot.n_hands)
    theta = demos.theta[:, :, perm] * signs
    x = demos.x[:, :, cols] * flip
    return demos.replace(theta=theta, x=x, h=demos.h[:, :, hands], objects=demos.objects[:, cols] * flip,
                         meta=dict(demos.meta, mirrored=True))


def teach_task(name: str, robot=None, root=None, progress: bool = False, save: bool = True) -> DemoSet:
    """Generate a task's demonstrations with the synthetic teacher and (by default) save them.

    ``robot`` defaults to the scene's (:attr:`TaskFolder.robot`). A scene with ``mirror_of = "other"``
    records the mirror image of the other task's demonstrations (by its ``[mirror]`` table).
    """
    task = load(name, root)
    robot = task.robot if robot is None else robot
    source = task.scene.get("mirror_of")
    if source:
        demos = mirror_demos(teach(load(source, root).scene, robot, progress=progress), robot, task.scene)
        demos = demos.replace(meta=dict(demos.meta, task=name, mirror_of=source))
    else:
        demos = teach(task.scene, robot, progress=progress)
    if save:
        demos.save(task.demos_path)
    return demos

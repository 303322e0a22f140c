"""A physics check in MuJoCo: the robot from its URDF, driven by position actuators, the task's
object a free body on a table that a closed hand holds, and a :class:`pbdqp.Controller` called at
the control rate with the simulated joint angles (the closed loop of the paper's VIII, on a plant
that does not follow commands exactly).

The model, as built by :class:`MujocoScene`:

- the robot: the URDF compiled by MuJoCo (every link a body, its inertial as given, masses and
  inertias bounded below by 1e-4 kg and 1e-8 kg m²), fixed base; no collision geometry (the check
  is of tracking and grasping, not of the arm's contacts); gravity compensated on the robot's
  bodies (MuJoCo's ``gravcomp``), as a robot's low-level controller does;
- every movable joint: a position servo, torque kp (θ_command − θ) + kv (θ̇_command − θ̇) within the
  URDF's effort limit (two MuJoCo actuators: a position one and a velocity one), with a reflected
  motor inertia (armature); θ̇_command is the change of the command over the tick, fed forward as
  position-controlled robots do (``velocity_feedforward=False``: θ̇_command = 0, a servo whose damping
  resists every motion, so that the closed loop lags). The gains are those of a servo of a
  given bandwidth ω and damping ratio ζ on the joint's own inertia M_ii (the joint-space mass
  matrix at the rest posture, armature included): kp = M_ii ω², kv = 2 ζ M_ii ω, so one setting
  suits a 0.3 kg humanoid arm and a 4 kg industrial link alike; joints outside the robot's controlled set are held at their fixed
  values;
- the object: a box (free body) whose centre is the object's position, resting on a table (a
  static box under it); a hand whose command closes within the grasp tolerance of its grasp point
  holds the object (a weld equality at the relative pose of that moment, softer than the table's
  contact: :data:`HOLD_TIMECONST`) until it opens. The object slides on the table with a friction
  coefficient of 0.25 by default (felt on a polished board; at MuJoCo's default of 1 a 4 cm tall
  piece dragged a few millimetres into the table tips over).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from tqdm.auto import tqdm

from ..kinematics import so3
from ..kinematics.packages import resolve
from ..scenes.evaluate import GRASP_TOLERANCE, closed_interval, goal_point
from ..learning.frames import check_transforms, yaw_of, yaw_transform
from ..geometry.shapes import obstacles_from_scene
from ..scenes.folders import grasp_points, nominal_frames

try:
    import mujoco
except ImportError:  # pragma: no cover - the sim extra is optional
    mujoco = None

#: compiler options added to the URDF (every link a body, absolute mesh paths, masses bounded)
COMPILER = '<mujoco><compiler strippath="false" fusestatic="false" discardvisual="true" ' \
           'boundmass="1e-4" boundinertia="1e-8" angle="radian"/></mujoco>'


#: seconds, time constant of the weld of a closed hand: softer than the object's contact with the
#: table (MuJoCo's default 0.02 s), so that a hand a few millimetres too low drags the object along
#: the table instead of pressing it into it
HOLD_TIMECONST = 0.1

#: metres: robot–obstacle distances under this are recorded (MuJoCo's contact margin). 0: only
#: touches (a positive margin, even with an equal gap, changed the Panda's closed loop near the
#: wall in MuJoCo 3: grasp 4.6 → 27 mm with a 5 cm margin, no contact made)
OBSTACLE_WATCH = 0.0

#: contact bits: the robot's collision geometry touches only obstacles (not the table, the object
#: or itself); the object touches the table and the obstacles
ROBOT_BIT, OBSTACLE_BIT = 2, 2


def available() -> bool:
    """Whether MuJoCo imports (``pip install "pbdqp[sim]"``)."""
    return mujoco is not None


def add_obstacle(spec, name: str, ob) -> None:
    """An obstacle (:mod:`pbdqp.geometry.shapes`) as a static geom of the world that only the
    robot's collision geometry touches, reporting distances under :data:`OBSTACLE_WATCH`."""
    types = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
             "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE, "plane": mujoco.mjtGeom.mjGEOM_PLANE}
    if ob.shape not in types:
        raise ValueError(f"no MuJoCo geom for an obstacle of shape {ob.shape!r}")
    size = {"box": lambda: (ob.size / 2).tolist(), "sphere": lambda: [ob.radius, 0, 0],
            "capsule": lambda: [ob.radius, ob.length / 2, 0], "plane": lambda: [0, 0, 0.01]}[ob.shape]()
    R = ob.rotation
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).reshape(9))
    geom = spec.worldbody.add_geom(name=name, type=types[ob.shape], size=size, pos=ob.position.tolist(), quat=quat.tolist())
    geom.contype, geom.conaffinity = 0, OBSTACLE_BIT
    if OBSTACLE_WATCH > 0:
        geom.margin, geom.gap = OBSTACLE_WATCH, OBSTACLE_WATCH
    geom.rgba = [0.75, 0.22, 0.17, 0.8]


def mujoco_urdf(robot, collision: bool = False) -> str:
    """The robot's URDF text prepared for MuJoCo's compiler: package:// mesh paths resolved to
    files, collision geometry removed (the robot has no contacts) unless ``collision``, and
    :data:`COMPILER` inserted (a ``<mujoco>`` element the file may hold is replaced)."""
    text = robot.urdf_path.read_text()
    if not collision:
        text = re.sub(r"<collision\b.*?</collision>", "", text, flags=re.S)
    text = re.sub(r"<mujoco\b.*?</mujoco>", "", text, flags=re.S)

    def absolute(match):
        name = match.group(2)
        path = resolve(name, robot.package_dirs) if name.startswith("package://") else (robot.urdf_path.parent / name)
        return f'{match.group(1)}"{path}"'
    text = re.sub(r'(<mesh\b[^>]*?filename=)"([^"]+)"', absolute, text)
    return re.sub(r"(<robot\b[^>]*>)", r"\1" + COMPILER, text, count=1)


@dataclass
class Simulation:
    """What a run of :meth:`MujocoScene.run` recorded, one row per control tick.

    Attributes
    ----------
    t : (N,) seconds
    command : (N, n_joints) radians, the Controller's command sent at each tick
    measured : (N, n_joints) radians, the simulated joint angles the Controller was given
    hands : (N, 3 n_hands) metres, the simulated hand positions
    object : (N, 3) metres, the object's centre
    closed : (N, n_hands) bool, the hand commands in force
    held : (N, n_hands) bool, whether each hand held the object (welded)
    grasp_distance : {hand: metres}, hand to grasp point when its command first closes
    object_final : (3,) metres, where the object rests after the motion and ``settle`` seconds
    goal_distance : {hand: metres}, the object's grasp point at the end to the scene's goal
    release_distance : {hand: metres}, the object's grasp point when the hand opens to the goal
        (a task that lets go above the table: the object falls from there)
    obstacle_distance : metres, the smallest distance MuJoCo found between the robot's collision
        geometry or the object and an obstacle when within :data:`OBSTACLE_WATCH` of one (negative:
        overlap; inf: never that close; None: no obstacle); obstacle_contacts : int, the ticks at
        which they touched or overlapped; object_obstacle_distance : the same for the object alone
        (it collides with the obstacles and the table, not with the robot that holds it)
    tracking : {"max_rad", "rms_rad", "max_hand_m", "rms_hand_m"}: simulated joints against the
        command of the tick before, and the hand positions those give (pinocchio) against the ones
        the commands give; for a robot holding hands in orientation also "max_turn_deg", the largest
        angle between the simulated and the commanded frames of those hands
    """

    t: np.ndarray
    command: np.ndarray
    measured: np.ndarray
    hands: np.ndarray
    object: np.ndarray
    closed: np.ndarray
    held: np.ndarray
    grasp_distance: dict
    object_final: np.ndarray
    goal_distance: dict
    release_distance: dict
    tracking: dict = field(default_factory=dict)
    obstacle_distance: float | None = None
    obstacle_contacts: int = 0
    object_obstacle_distance: float | None = None

    def summary(self) -> str:
        """One line per active hand and one for the tracking error, in millimetres."""
        lines = [f"{h}: grasp {1e3 * g:.1f} mm, released {1e3 * self.release_distance[h]:.1f} mm from the goal, "
                 f"at rest {1e3 * self.goal_distance[h]:.1f} mm" if g is not None else f"{h}: never closed"
                 for h, g in self.grasp_distance.items()]
        tr = self.tracking
        lines.append(f"tracking: joints max {tr['max_rad']:.4f} rad (RMS {tr['rms_rad']:.4f}), "
                     f"hands max {1e3 * tr['max_hand_m']:.1f} mm (RMS {1e3 * tr['rms_hand_m']:.1f})")
        return "\n".join(lines)


class MujocoScene:
    """The robot, the object and a table in MuJoCo (see the module's description).

    Parameters
    ----------
    robot : :class:`pbdqp.Robot`
    scene : dict, the task's scene (object offsets per hand, goal, active hands)
    object_position : (3,) metres, the object's position (the scene's object point)
    yaw : radians, the object's turn about the vertical (its box and grasp points turn with it)
    frames : dict name → (4, 4), the scene's other task frames (a goal...), default their scene poses;
        a task-parameterized controller is given them and the object's pose
    bandwidth : Hz, the servos' bandwidth ω / 2π
    damping_ratio : ζ of the servos
    kp, kv : N m / rad and N m s / rad (N / m, N s / m on prismatic joints), scalars or one per
        movable joint (:attr:`joint_names`): given, they replace the gains from the bandwidth
    armature : kg m², reflected motor inertia added to every joint
    velocity_feedforward : whether the servos track the commanded velocity (see above)
    timestep : seconds, the physics step
    object_size : (3,) metres, the box's sides; object_mass : kg; object_friction : sliding
        friction coefficient of the object on the table
    grasp_tolerance : metres, how close a closing hand must be to take hold
    obstacles : sequence of :mod:`pbdqp.geometry` obstacles, default the scene's ``[[obstacles]]``;
        with any, the robot keeps its URDF's collision geometry (convex hulls, as MuJoCo collides
        meshes), which touches only the obstacles, and :meth:`run` records their distances
    """

    def __init__(self, robot, scene, object_position, yaw: float = 0.0, frames=None, bandwidth: float = 8.0, damping_ratio: float = 1.0,
                 kp=None, kv=None, armature: float = 0.005, timestep: float = 0.002, velocity_feedforward: bool = True,
                 object_size=(0.02, 0.02, 0.04), object_mass: float = 0.02, object_friction: float = 0.25,
                 grasp_tolerance: float = GRASP_TOLERANCE, obstacles=None):
        if mujoco is None:
            raise ImportError('the physics check needs MuJoCo: pip install "pbdqp[sim]"')
        for name, value in (("bandwidth", bandwidth), ("damping_ratio", damping_ratio), ("timestep", timestep),
                            ("object_mass", object_mass), ("object_friction", object_friction)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number, got {value}")
        if not np.isfinite(armature) or armature < 0:
            raise ValueError(f"armature must be a number ≥ 0 (kg m²), got {armature}")
        self.robot, self.scene = robot, scene
        self.velocity_feedforward = bool(velocity_feedforward)
        self.grasp_tolerance = float(grasp_tolerance)
        centre = np.asarray(object_position, float)
        if centre.shape != (3,) or not np.isfinite(centre).all():
            raise ValueError(f"object_position must be 3 finite values (metres), got {object_position!r}")
        self.o = grasp_points(scene, centre, robot, yaw=yaw)
        self.frames = nominal_frames(scene)
        unknown = sorted(set(frames or {}) - set(self.frames))
        if unknown:
            raise ValueError(f"unknown frames {unknown}: the scene's frames are {sorted(self.frames)}")
        self.frames.update({name: check_transforms(f"frames[{name!r}]", T) for name, T in (frames or {}).items()})
        self.frames["object"] = yaw_transform(centre, yaw)
        size = np.asarray(object_size, float)
        self.obstacles = obstacles_from_scene(scene) if obstacles is None else list(obstacles)
        spec = mujoco.MjSpec.from_string(mujoco_urdf(robot, collision=bool(self.obstacles)))
        for geom in spec.geoms:  # the robot's (collision geometry only: visuals are discarded)
            geom.contype, geom.conaffinity = ROBOT_BIT, 0
        spec.option.timestep = float(timestep)
        for body in spec.bodies:
            if body.name != "world":
                body.gravcomp = 1.0
        bodies = {b.name for b in spec.bodies}
        missing = [h for h in robot.hand_names if h not in bodies]
        if missing:
            raise ValueError(f"hand frames {missing} are not links of {robot.urdf_path.name}: MuJoCo has no body for them")
        self.joint_names = [j.name for j in spec.joints]
        pin_joints = [robot.model.joints[robot.model.getJointId(name)] for name in self.joint_names]
        # where each MuJoCo joint's value sits in pinocchio's q, and whether it is a (cos, sin) pair
        self._pin_q = [(jm.idx_q, jm.nq) for jm in pin_joints]
        efforts = [float(robot.model.effortLimit[jm.idx_v]) for jm in pin_joints]
        # one position actuator per joint (the gains are set below, from the inertia), then one velocity
        # actuator per joint (the servo's damping on the velocity error: the commanded velocity fed forward)
        for kind in ("servo", "damper"):
            for j, effort in zip(spec.joints, efforts):
                act = spec.add_actuator(name=f"{kind}_{j.name}", target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
                if kind == "servo":
                    j.armature = float(armature)
                    act.set_to_position(kp=1.0, kv=0.0)
                else:
                    act.set_to_velocity(kv=1.0)
                if np.isfinite(effort) and effort > 0:  # the URDF's effort limit bounds the actuator's torque
                    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                    act.forcerange = [-effort, effort]
        table = spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.3, 0.01],
                                        pos=[centre[0], centre[1], centre[2] - size[2] / 2 - 0.01])
        table.rgba = [0.6, 0.45, 0.3, 1]
        for i, ob in enumerate(self.obstacles):
            add_obstacle(spec, f"obstacle_{i}", ob)
        body = spec.worldbody.add_body(name="object", pos=centre.tolist())
        body.add_freejoint(name="object_free")
        box = body.add_geom(name="object_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=(size / 2).tolist(), mass=float(object_mass))
        box.contype = 1 | OBSTACLE_BIT  # the table and the obstacles (not the robot, which holds it)
        box.friction = [float(object_friction), 0.005, 0.0001]  # MuJoCo uses the larger of two geoms' frictions
        table.friction = [float(object_friction), 0.005, 0.0001]
        for h in robot.hand_names:
            spec.add_equality(name=f"hold_{h}", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                              name1=h, name2="object", active=False, solref=[HOLD_TIMECONST, 1.0])
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in self.joint_names])
        self._dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in self.joint_names])
        self._controlled = np.array([self.joint_names.index(n) for n in robot.joint_names])
        self._hand_body = np.array([m.body(h).id for h in robot.hand_names])
        self._object_body = m.body("object").id
        self._object_qpos = m.jnt_qposadr[m.joint("object_free").id]
        self._weld = np.array([m.equality(f"hold_{h}").id for h in robot.hand_names])
        self._obstacle_geoms = {m.geom(f"obstacle_{i}").id for i in range(len(self.obstacles))}
        self._object_geom = m.geom("object_box").id
        R0 = self.frames["object"][:3, :3]
        self._offsets = (self.o.reshape(-1, 3) - centre) @ R0  # grasp points in the object's frame
        self.set_posture(robot.rest)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, self.data, M)
        inertia = np.diag(M)[self._dof]
        omega = 2 * np.pi * float(bandwidth)
        self.kp = self._gain("kp", kp, inertia * omega ** 2)
        self.kv = self._gain("kv", kv, 2 * float(damping_ratio) * inertia * omega)
        nj = len(self.joint_names)
        m.actuator_gainprm[:nj, 0] = self.kp
        m.actuator_biasprm[:nj, 1] = -self.kp
        m.actuator_gainprm[nj:, 0] = self.kv
        m.actuator_biasprm[nj:, 2] = -self.kv

    def _gain(self, name, given, default):
        if given is None:
            return default
        value = np.broadcast_to(np.asarray(given, float), default.shape) if np.ndim(given) == 0 else np.asarray(given, float)
        if value.shape != default.shape or not np.all(np.isfinite(value)) or np.any(value <= 0):
            raise ValueError(f"{name} must be a positive number or {len(default)} of them (one per joint of "
                             f"{self.joint_names}), got {given!r}")
        return value.copy()

    # ---------------------------------------------------------------- state
    def joint_values(self, theta) -> np.ndarray:
        """MuJoCo's joint angles (one per movable URDF joint) for the robot's θ: the joints outside
        the robot's set at their fixed values."""
        q = self.robot.configuration(theta)
        return np.array([q[i] if nq == 1 else np.arctan2(q[i + 1], q[i]) for i, nq in self._pin_q])

    def set_posture(self, theta) -> None:
        """Put the robot at θ at rest (velocities zero), the actuators holding it, the object at its
        start, and recompute the kinematics."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        values = self.joint_values(theta)
        d.qpos[self._qpos] = values
        d.ctrl[:len(values)] = values
        d.ctrl[len(values):] = 0.0
        T = self.frames["object"]
        d.qpos[self._object_qpos:self._object_qpos + 3] = T[:3, 3]
        half = 0.5 * yaw_of(T)
        d.qpos[self._object_qpos + 3:self._object_qpos + 7] = [np.cos(half), 0.0, 0.0, np.sin(half)]
        d.eq_active[:] = False
        mujoco.mj_forward(self.model, d)

    def measured(self) -> np.ndarray:
        """The simulated θ (n_joints,), radians."""
        return self.data.qpos[self._qpos[self._controlled]].copy()

    def hands(self) -> np.ndarray:
        """The simulated hand positions (3 n_hands,), metres."""
        return self.data.xpos[self._hand_body].reshape(-1).copy()

    def object_points(self) -> np.ndarray:
        """The object's grasp points now (3 n_hands,), metres: its pose applied to the offsets."""
        d = self.data
        R = d.xmat[self._object_body].reshape(3, 3)
        return (d.xpos[self._object_body] + self._offsets @ R.T).reshape(-1)

    def _hold(self, hand: int) -> None:
        """Weld ``hand`` to the object at their relative pose now."""
        d, m = self.data, self.model
        b1, b2 = self._hand_body[hand], self._object_body
        R1 = d.xmat[b1].reshape(3, 3)
        rel_pos = R1.T @ (d.xpos[b2] - d.xpos[b1])
        q1_inv, rel_quat = np.empty(4), np.empty(4)
        mujoco.mju_negQuat(q1_inv, d.xquat[b1])
        mujoco.mju_mulQuat(rel_quat, q1_inv, d.xquat[b2])
        e = self._weld[hand]
        m.eq_data[e, 0:3] = 0.0
        m.eq_data[e, 3:6] = rel_pos
        m.eq_data[e, 6:10] = rel_quat
        m.eq_data[e, 10] = 1.0  # position and orientation: the fingers hold the object
        d.eq_active[e] = True

    # ---------------------------------------------------------------- run
    def run(self, controller, control_dt: float = 0.01, settle: float = 0.5, progress: bool | None = None,
            hold: tuple | None = None) -> Simulation:
        """Run the skill in closed loop: reset the controller at the object, put the robot at its
        start posture, then every ``control_dt`` seconds give the controller the simulated θ (and
        the object's grasp points, until a hand first holds it: the skill's hand–object targets are
        relative to where the object was taken, for the rest of the motion), send its command to the actuators and step the
        physics; after the skill's last step the commands stay and the physics runs ``settle``
        more seconds.

        Parameters
        ----------
        controller : :class:`pbdqp.Controller` of the skill, for this scene's robot
        control_dt : seconds between ticks, a whole number of physics steps
        settle : seconds simulated after the motion, the last command held
        progress : tqdm bar (default: when the run has more than 2000 ticks)
        hold : (start, duration) seconds: the arm held where it is from ``start`` for ``duration``
            (its servos given the posture it had then, whatever the controller commands, as a person
            or a fixture holding it would), then freed; the controller keeps being fed the measured θ
        """
        if hold is not None:
            start_hold, duration = (float(v) for v in hold)
            if not (start_hold >= 0 and duration > 0):
                raise ValueError(f"hold must be (start ≥ 0, duration > 0) seconds, got {hold}")
        if controller.robot.identity() != self.robot.identity():
            raise ValueError("the controller drives another robot than this scene's")
        sub = control_dt / self.model.opt.timestep
        if not control_dt > 0 or abs(sub - round(sub)) > 1e-9:
            raise ValueError(f"control_dt must be a positive multiple of the physics step {self.model.opt.timestep} s, got {control_dt}")
        sub = int(round(sub))
        skill, robot = controller.skill, self.robot
        commands_h = skill.hand_commands() > 0.5
        command = controller.reset(self.o, frames=self.frames if skill.frames is not None else None)
        self.set_posture(command)
        n_ticks = int(np.ceil((skill.T - 1) * float(skill.t[1] - skill.t[0]) / control_dt - 1e-9))
        rows = {k: [] for k in ("t", "command", "measured", "hands", "object", "points", "closed", "held")}
        held, taken = np.zeros(robot.n_hands, dtype=bool), False
        o_given = self.o.copy()
        bar = tqdm(total=n_ticks, desc="MuJoCo", disable=not (n_ticks > 2000 if progress is None else progress))
        self._closest, self._object_closest, self._touched, contacts = np.inf, np.inf, False, 0
        held_at = None
        while not controller.done:
            theta = self.measured()
            if not taken:
                o_given = self.object_points()
            command = controller.step(theta, object_position=o_given, dt=control_dt)
            closed = commands_h[min(int(round(controller.j)), skill.T - 1)]
            points = self.object_points().reshape(-1, 3)
            hands = self.hands().reshape(-1, 3)
            for k in range(robot.n_hands):
                if closed[k] and not held[k] and np.linalg.norm(hands[k] - points[k]) <= self.grasp_tolerance:
                    self._hold(k)
                    held[k] = taken = True
                elif not closed[k] and held[k]:
                    self.data.eq_active[self._weld[k]] = False
                    held[k] = False
            values = self.joint_values(command)
            nj = len(values)
            if hold is not None and start_hold <= self.data.time < start_hold + duration:
                if held_at is None:
                    held_at = self.joint_values(theta)  # the posture the arm is held at
                values = held_at
                self.data.ctrl[nj:] = 0.0
            if self.velocity_feedforward and not (hold is not None and held_at is values):
                self.data.ctrl[nj:] = (values - self.data.ctrl[:nj]) / control_dt  # the commanded velocity
            self.data.ctrl[:nj] = values
            for row, value in (("t", self.data.time), ("command", command), ("measured", theta),
                               ("hands", hands.reshape(-1)), ("object", self.data.xpos[self._object_body].copy()),
                               ("points", points.reshape(-1)),
                               ("closed", closed.copy()), ("held", held.copy())):
                rows[row].append(value)
            if self._obstacle_geoms:  # watched at every physics step
                for _ in range(sub):
                    mujoco.mj_step(self.model, self.data)
                    self._watch_obstacles()
            else:
                mujoco.mj_step(self.model, self.data, nstep=sub)
            if self._touched:
                contacts += 1
                self._touched = False
            bar.update()
        bar.close()
        for k in range(robot.n_hands):
            if held[k] and commands_h[-1, k]:
                continue  # a skill that ends holding keeps holding
            self.data.eq_active[self._weld[k]] = False
        mujoco.mj_step(self.model, self.data, nstep=int(round(settle / self.model.opt.timestep)))
        out = {k: np.array(v) for k, v in rows.items()}
        sim = self._summarise(out, skill)
        if self.obstacles:
            sim.obstacle_distance, sim.obstacle_contacts = float(self._closest), contacts
            sim.object_obstacle_distance = float(self._object_closest)
        return sim

    def _watch_obstacles(self) -> None:
        """Record the smallest robot–obstacle distance of the contacts MuJoCo found, and a touch."""
        d = self.data
        for c in d.contact[:d.ncon]:
            if (c.geom1 in self._obstacle_geoms) != (c.geom2 in self._obstacle_geoms):
                self._closest = min(self._closest, float(c.dist))
                self._touched |= c.dist <= 0.0
                if self._object_geom in (c.geom1, c.geom2):
                    self._object_closest = min(self._object_closest, float(c.dist))

    def _summarise(self, rows, skill) -> Simulation:
        robot, scene = self.robot, self.scene
        active = [robot.hand_names.index(h) for h in scene.get("active_hands", robot.hand_names)]
        final_points = self.object_points().reshape(-1, 3)
        grasp, goal, release = {}, {}, {}
        for k in active:
            name = robot.hand_names[k]
            target = goal_point(scene, self.o[3 * k:3 * k + 3], name, self.frames)
            interval = closed_interval(rows["closed"][:, k].astype(float))
            if interval is None:
                grasp[name] = release[name] = None
            else:
                start, stop = interval
                where = rows["object"][start] + self._offsets[k]  # the object has not turned before the grasp
                grasp[name] = float(np.linalg.norm(rows["hands"][start, 3 * k:3 * k + 3] - where))
                release[name] = float(np.linalg.norm(rows["points"][stop, 3 * k:3 * k + 3] - target))
            goal[name] = float(np.linalg.norm(final_points[k] - target))
        lag = rows["measured"][1:] - rows["command"][:-1]
        (p_cmd, R_cmd, _, _), (p_sim, R_sim, _, _) = robot.hand_poses(rows["command"][:-1]), robot.hand_poses(rows["measured"][1:])
        hand_err = np.linalg.norm((p_sim - p_cmd).reshape(len(lag), -1, 3), axis=2)
        tracking = {"max_rad": float(np.abs(lag).max()), "rms_rad": float(np.sqrt((lag ** 2).mean())),
                    "max_hand_m": float(hand_err.max()), "rms_hand_m": float(np.sqrt((hand_err ** 2).mean()))}
        if robot.orientation:  # the hands held in orientation: how far the simulated frame turns from the command's
            held = [robot.hand_names.index(h) for h in robot.orientation]
            tracking["max_turn_deg"] = float(np.degrees(so3.angle(R_sim[:, held], R_cmd[:, held])).max())
        return Simulation(rows["t"], rows["command"], rows["measured"], rows["hands"], rows["object"], rows["closed"],
                          rows["held"], grasp, self.data.xpos[self._object_body].copy(), goal, release, tracking)

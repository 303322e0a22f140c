"""Meshcat playback of reproductions: the robot from its URDF visuals, the table, the objects (an
object follows its hand while the hand is closed), demonstrated / generalised / reproduced hand paths,
optional covariance ellipsoids, all as a meshcat animation with its time slider.

A real meshcat server runs on 127.0.0.1 for as long as the :class:`Playback` is open;
:meth:`Playback.save_html` writes one standalone page (the viewer's JavaScript inlined, no CDN).
"""

from __future__ import annotations

import atexit
import contextlib
import copy
import io
import weakref
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..geometry.shapes import obstacles_from_scene
from ..kinematics.packages import search_dirs
from ..scenes.evaluate import GRASP_TOLERANCE, object_path
from ..util.files import write_text

COLORS = {"demo": 0x999999, "generalised": 0x1f77b4, "reproduced": 0x111111, "object": 0xff7f0e, "table": 0x8b6b4a, "obstacle": 0xc0392b,
          "ellipsoid": 0xd62728}
_OPEN = weakref.WeakSet()


#: the visual models read in this process: (URDF file, its mtime and size, the folders searched,
#: the model's joints) → pinocchio's GeometryModel (:func:`_visual_model`)
_VISUAL_MODELS: dict = {}


def _visual_model(robot):
    """pinocchio's visual geometry model of the robot, meshes found through ``package://`` search:
    a copy of its own for every caller (its geometry objects' placements, paths and colours are
    what playback reads; it draws the meshes from their files). pinocchio loads every visual mesh
    to build it (0.7–1 s for the Panda), so it is read once per URDF file as it is on disk, search
    folders and model (a locked joint makes another model) in a process."""
    dirs = [str(d) for d in search_dirs(robot.package_dirs)]
    path = Path(robot.urdf_path)
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size, tuple(dirs), tuple(robot.model.names), robot.model.nq)
    if key not in _VISUAL_MODELS:
        try:
            _VISUAL_MODELS[key] = pin.buildGeomFromUrdf(robot.model, str(path), pin.GeometryType.VISUAL, package_dirs=dirs)
        except (RuntimeError, ValueError) as exc:
            raise FileNotFoundError(f"{robot.urdf_path.name}: {exc} (folders searched for package:// URIs: "
                                    f"{', '.join(dirs) or 'none'})") from None
    return copy.deepcopy(_VISUAL_MODELS[key])


def _color(go) -> int:
    r, gr, b = (int(np.clip(c, 0, 1) * 255) for c in go.meshColor[:3])
    return r << 16 | gr << 8 | b


def _visual(go, g):
    """(meshcat geometry, material or None for a Collada file's own, offset (4, 4)) of one geometry."""
    shape = go.geometry
    kind = type(shape).__name__
    material = g.MeshLambertMaterial(color=_color(go))
    if kind == "Box":
        return g.Box(list(2 * np.asarray(shape.halfSide))), material, np.eye(4)
    if kind == "Cylinder":  # meshcat cylinders run along y, URDF ones along z
        return g.Cylinder(2 * shape.halfLength, shape.radius), material, _rot_x(np.pi / 2)
    if kind == "Sphere":
        return g.Sphere(shape.radius), material, np.eye(4)
    path = Path(go.meshPath) if go.meshPath else None
    if path is None:
        raise ValueError(f"a {kind} geometry, which playback cannot draw")
    if not path.is_file():
        raise OSError(f"mesh file {path} not found")
    offset = np.diag(list(np.asarray(go.meshScale, float)) + [1.0])
    suffix = path.suffix.lower()
    if suffix == ".stl":
        return g.StlMeshGeometry.from_file(str(path)), material, offset
    if suffix == ".obj":
        return g.ObjMeshGeometry.from_file(str(path)), material, offset
    if suffix == ".dae":
        return ColladaFile(path, g), None, offset
    raise ValueError(f"mesh format {suffix!r} of {path.name} (STL, OBJ and DAE are drawn)")


class ColladaFile:
    """A Collada (.dae) mesh sent whole to meshcat's three.js loader, which keeps its materials;
    texture images it names are inlined as data URLs."""

    def __init__(self, path: Path, g):
        import base64
        import uuid

        self.path = ""
        self.uuid = str(uuid.uuid1())
        self.data = Path(path).read_text()
        self.resources = {}
        root = ET.fromstring(self.data.encode())
        for element in root.iter():
            if element.tag.endswith("init_from") and element.text and element.text.lower().endswith((".png", ".jpg", ".jpeg")):
                image = (Path(path).parent / element.text).resolve()
                if not image.is_file():
                    raise OSError(f"texture {element.text} of {Path(path).name} not found")
                kind = "png" if image.suffix.lower() == ".png" else "jpeg"
                self.resources[element.text] = f"data:image/{kind};base64," + base64.b64encode(image.read_bytes()).decode()

    def lower(self):
        return {"type": "set_object", "path": self.path,
                "object": {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [], "materials": [],
                           "object": {"uuid": self.uuid, "type": "_meshfile_object", "format": "dae", "data": self.data,
                                      "resources": self.resources, "matrix": list(np.eye(4).flatten())}}}


def _close_all():
    for pb in list(_OPEN):
        pb.close()


atexit.register(_close_all)


def _rot_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def _translation(p):
    T = np.eye(4)
    T[:3, 3] = p
    return T


class Playback:
    """A meshcat scene for one robot.

    Parameters
    ----------
    robot : Robot

    Use as a context manager (or call :meth:`close`): the meshcat server subprocess is stopped on
    close, and at interpreter exit for any playback left open.
    """

    def __init__(self, robot):
        import meshcat
        import meshcat.geometry as g

        self._g = g
        self.robot = robot
        self.scene = None
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL; `url` gives it
            self.vis = meshcat.Visualizer()
        _OPEN.add(self)
        self.vis.delete()
        self.vis["/Grid"].set_property("visible", False)
        self.vis["/Axes"].set_property("visible", False)
        self.vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        self.vis["/Background"].set_property("bottom_color", [1.0, 1.0, 1.0])
        self.geom_model = _visual_model(robot)
        self.geom_data = self.geom_model.createData()
        self._geometries, failed = [], []
        for k, go in enumerate(self.geom_model.geometryObjects):
            try:
                obj, material, offset = _visual(go, g)
            except (OSError, ValueError) as exc:
                failed.append(f"{go.name} ({exc})")
                continue
            path = f"robot/{k}_{go.name}"
            if material is None:  # a Collada file with its own materials
                obj.path = self.vis[path].path.lower()
                self.vis[path].window.send(obj)
            else:
                self.vis[path].set_object(obj, material)
            self._geometries.append((k, path, offset))
        if failed:
            raise ValueError(f"cannot draw {len(failed)} of {len(self.geom_model.geometryObjects)} visual geometries "
                             f"of {robot.urdf_path.name}: " + "; ".join(failed))
        self._place_camera()
        self._reproductions = []
        self._objects = []
        self.set_posture(robot.rest)

    # -------------------------------------------------------------- scene
    def _place_camera(self, target=None):
        """Look at ``target`` (default: in front of the hands' bases) from the front right and above,
        from a distance proportional to the robot's reach."""
        base, reach = self.robot.reach()
        size = float(reach.max())
        if target is None:
            target = base.mean(axis=0) + [0.25 * size, 0.0, -0.05 * size]
        self.vis["/Cameras/default"].set_transform(_translation(target))
        # meshcat's camera frame is y-up: (x, y, z) there = (x, z, −y) in the world
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", list(size * np.array([1.1, 0.6, -0.75])))

    @property
    def url(self) -> str:
        """The live viewer's address (on 127.0.0.1)."""
        return self.vis.url()

    def _poses(self, theta):
        q = self.robot.configuration(theta)
        pin.forwardKinematics(self.robot.model, self.robot.data, q)
        pin.updateGeometryPlacements(self.robot.model, self.robot.data, self.geom_model, self.geom_data)
        return [(path, self.geom_data.oMg[k].homogeneous @ offset) for k, path, offset in self._geometries]

    def set_posture(self, theta):
        """Show the robot at θ (n_joints,) radians."""
        for path, T in self._poses(np.asarray(theta, float)):
            self.vis[path].set_transform(T)

    def add_scene(self, scene: dict):
        """A table under the scene's object, map region and goal (sized from them and the robot's
        reach), and the camera turned to it."""
        g = self._g
        o = np.array(scene["object"]["position"], float)
        m = scene.get("map", {})
        z = float(m.get("z", o[2]))
        points = [o[:2], np.array([m.get("x", [o[0]])[0], m.get("y", [o[1]])[0]]), np.array([m.get("x", [o[0]])[-1], m.get("y", [o[1]])[-1]])]
        goal = scene.get("goal", {})
        if goal.get("frame", "world") == "world" and "position" in goal:
            points.append(np.array(goal["position"], float)[:2])
        lo, hi = np.min(points, axis=0), np.max(points, axis=0)
        margin = 0.15 * float(self.robot.reach()[1].max())
        size = [hi[0] - lo[0] + 2 * margin, hi[1] - lo[1] + 2 * margin, 0.01 * max(1.0, margin / 0.05)]
        self.vis["scene/table"].set_object(g.Box(size), g.MeshLambertMaterial(color=COLORS["table"], opacity=0.6, transparent=True))
        self.vis["scene/table"].set_transform(_translation([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, z - size[2] / 2 - 0.005]))
        self._place_camera(np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, z]))
        self.add_obstacles(obstacles_from_scene(scene))
        self.scene = scene

    def add_obstacles(self, obstacles):
        """Draw obstacles (:mod:`pbdqp.geometry.shapes`): boxes and balls as they are, a capsule as a
        cylinder with two balls, a plane as a 1 m square slab under its surface."""
        g = self._g
        material = g.MeshLambertMaterial(color=COLORS["obstacle"], opacity=0.7, transparent=True)
        for i, ob in enumerate(obstacles):
            path = f"scene/obstacles/{i}"
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = ob.rotation, ob.position
            if ob.shape == "box":
                self.vis[path].set_object(g.Box(ob.size.tolist()), material)
            elif ob.shape == "sphere":
                self.vis[path].set_object(g.Sphere(ob.radius), material)
            elif ob.shape == "capsule":  # meshcat's cylinder runs along its y axis
                self.vis[path + "/body"].set_object(g.Cylinder(ob.length, ob.radius), material)
                self.vis[path + "/body"].set_transform(_rot_x(np.pi / 2))
                for k, end in enumerate((-1, 1)):
                    self.vis[f"{path}/end{k}"].set_object(g.Sphere(ob.radius), material)
                    self.vis[f"{path}/end{k}"].set_transform(_translation([0, 0, end * ob.length / 2]))
            elif ob.shape == "plane":
                self.vis[path].set_object(g.Box([1.0, 1.0, 0.005]), material)
                T[:3, 3] = ob.position - 0.0025 * ob.normal
            else:
                raise ValueError(f"cannot draw an obstacle of shape {ob.shape!r}")
            self.vis[path].set_transform(T)

    def _line(self, path, points, color, width=1.0):
        g = self._g
        self.vis[path].set_object(g.Line(g.PointsGeometry(np.asarray(points, float).T), g.LineBasicMaterial(color=color, linewidth=width)))

    def add(self, rep, demos=None, skill=None, ellipsoid_steps=(), name: str = "reproduction"):
        """Add a reproduction: its reproduced hand paths, the objects, its task frames (axes), and
        (optionally) the demonstrated hand paths, the generalised path x̂ and covariance ellipsoids
        of Σ̂^x at the given steps; the motion becomes the scene's animation."""
        g = self._g
        n_hands = self.robot.n_hands
        active = range(n_hands)
        if self.scene:
            active = [self.robot.hand_names.index(h) for h in self.scene.get("active_hands", self.robot.hand_names)]
        for k in range(n_hands):
            sl = slice(3 * k, 3 * k + 3)
            self._line(f"{name}/reproduced/{k}", rep.x[:, sl], COLORS["reproduced"], 2.0)
            if demos is not None:
                for i in range(demos.n):
                    self._line(f"{name}/demos/{k}/{i}", demos.x[i, :, sl], COLORS["demo"])
            if skill is not None:
                self._line(f"{name}/generalised/{k}", skill.reference("x").mean[:, sl], COLORS["generalised"], 2.0)
        if skill is not None:
            ref = skill.reference("x")
            for step in ellipsoid_steps:
                for k in range(n_hands):
                    sl = slice(3 * k, 3 * k + 3)
                    w, V = np.linalg.eigh(ref.cov[step][sl, sl])
                    T = np.eye(4)
                    T[:3, :3] = V * np.sign(np.linalg.det(V))
                    T[:3, 3] = ref.mean[step, sl]
                    path = f"{name}/ellipsoids/{step}/{k}"
                    self.vis[path].set_object(g.Ellipsoid(list(np.sqrt(np.maximum(w, 1e-12)))),
                                              g.MeshLambertMaterial(color=COLORS["ellipsoid"], opacity=0.4, transparent=True))
                    self.vis[path].set_transform(T)
        moving = []  # (path, poses or points (T, ...), turn or None for full poses (T, 4, 4))
        goal = (self.scene or {}).get("goal", {})
        grasp_tol = float(goal.get("grasp_tolerance", goal.get("tolerance", GRASP_TOLERANCE)))
        frames = getattr(rep, "frames", None) or {}
        turn = np.eye(4)
        if "object" in frames:  # the object's box turns with its frame
            turn[:3, :3] = np.asarray(frames["object"])[:3, :3]
        for k in active:
            path = f"{name}/objects/{k}"
            self.vis[path].set_object(g.Box([0.02, 0.02, 0.03]), g.MeshLambertMaterial(color=COLORS["object"]))
            moving.append((path, object_path(rep, k, grasp_tol), turn))
        for fname, T in frames.items():  # the task frames as axes (x red, y green, z blue), 5 cm long
            path = f"{name}/frames/{fname}"
            self.vis[path].set_object(g.triad(0.05))
            self.vis[path].set_transform(np.asarray(T, float))
        turned = self.robot.orientations(rep.x) if self.robot.orientation else None  # (T, m, 3, 3)
        for i, hand in enumerate(self.robot.orientation):  # hands held in orientation: their frames' axes, 8 cm
            k = self.robot.hand_names.index(hand)
            poses = np.tile(np.eye(4), (len(rep.t), 1, 1))
            poses[:, :3, :3] = turned[:, i]
            poses[:, :3, 3] = rep.x[:, 3 * k: 3 * k + 3]
            path = f"{name}/hand_axes/{hand}"
            self.vis[path].set_object(g.triad(0.08))
            self.vis[path].set_transform(poses[0])
            moving.append((path, poses, None))
        self._reproductions.append(rep)
        self._objects.append(moving)
        self._animate(rep, moving)

    def _animate(self, rep, moving):
        import meshcat.animation as ma

        T = len(rep.t)
        fps = max(1, int(round((T - 1) / max(rep.t[-1] - rep.t[0], 1e-9))))
        anim = ma.Animation(default_framerate=fps)
        for i in range(T):
            with anim.at_frame(self.vis, i) as frame:
                for path, M in self._poses(rep.theta[i]):
                    frame[path].set_transform(M)
                for path, p, turn in moving:
                    frame[path].set_transform(p[i] if turn is None else _translation(p[i] + [0, 0, 0.015]) @ turn)
        self.vis.set_animation(anim, play=True, repetitions=1)
        self.n_frames = T
        self.fps = fps

    # -------------------------------------------------------------- output
    def save_html(self, path) -> Path:
        """Write the scene and its animation as one standalone HTML page (works offline)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text(path, self.vis.static_html())
        return path

    def close(self):
        """Stop the meshcat server subprocess."""
        window = getattr(getattr(self, "vis", None), "window", None)
        proc = getattr(window, "server_proc", None)
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except Exception:
                proc.kill()
        _OPEN.discard(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

"""Meshcat playback of reproductions: the robot from its URDF visuals, the table, the objects (an
object follows its hand while the hand is closed), demonstrated / generalised / reproduced hand paths,
optional covariance ellipsoids, all as a meshcat animation with its time slider.

A real meshcat server runs on 127.0.0.1 for as long as the :class:`Playback` is open;
:meth:`Playback.save_html` writes one standalone page (the viewer's JavaScript inlined, no CDN).
"""

from __future__ import annotations

import atexit
import contextlib
import io
import weakref
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..scenes.evaluate import GRASP_TOLERANCE, object_path

COLORS = {"demo": 0x999999, "generalised": 0x1f77b4, "reproduced": 0x111111, "object": 0xff7f0e, "table": 0x8b6b4a,
          "ellipsoid": 0xd62728}
_OPEN = weakref.WeakSet()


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
        # a camera sized for a 30 cm robot: target near the chest, looking from the front right
        self.vis["/Cameras/default"].set_transform(_translation([0.08, 0.0, -0.02]))
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [0.55, 0.3, -0.35])
        self.vis["/Grid"].set_property("visible", False)
        self.vis["/Axes"].set_property("visible", False)
        self.vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        self.vis["/Background"].set_property("bottom_color", [1.0, 1.0, 1.0])
        self.geom_model = pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL)
        self.geom_data = self.geom_model.createData()
        self._geometries = []
        for k, go in enumerate(self.geom_model.geometryObjects):
            shape = go.geometry
            kind = type(shape).__name__
            color = int(np.clip(go.meshColor[0], 0, 1) * 255) << 16 | int(np.clip(go.meshColor[1], 0, 1) * 255) << 8 | int(np.clip(go.meshColor[2], 0, 1) * 255)
            material = g.MeshLambertMaterial(color=color)
            offset = np.eye(4)
            if kind == "Box":
                obj = g.Box(list(2 * np.asarray(shape.halfSide)))
            elif kind == "Cylinder":
                obj = g.Cylinder(2 * shape.halfLength, shape.radius)
                offset = _rot_x(np.pi / 2)  # meshcat cylinders run along y, URDF ones along z
            elif kind == "Sphere":
                obj = g.Sphere(shape.radius)
            else:
                continue
            path = f"robot/{k}_{go.name}"
            self.vis[path].set_object(obj, material)
            self._geometries.append((k, path, offset))
        self._reproductions = []
        self._objects = []
        self.set_posture(robot.rest)

    # -------------------------------------------------------------- scene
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
        """The table under the scene's map region and the object markers of the scene."""
        g = self._g
        m = scene.get("map", {})
        z = float(m.get("z", scene["object"]["position"][2]))
        xr, yr = m.get("x", [0.0, 0.25]), m.get("y", [-0.2, 0.2])
        size = [xr[1] - xr[0] + 0.1, yr[1] - yr[0] + 0.1, 0.01]
        self.vis["scene/table"].set_object(g.Box(size), g.MeshLambertMaterial(color=COLORS["table"], opacity=0.6, transparent=True))
        self.vis["scene/table"].set_transform(_translation([(xr[0] + xr[1]) / 2, (yr[0] + yr[1]) / 2, z - 0.01 - 0.005]))
        self.scene = scene

    def _line(self, path, points, color, width=1.0):
        g = self._g
        self.vis[path].set_object(g.Line(g.PointsGeometry(np.asarray(points, float).T), g.LineBasicMaterial(color=color, linewidth=width)))

    def add(self, rep, demos=None, skill=None, ellipsoid_steps=(), name: str = "reproduction"):
        """Add a reproduction: its reproduced hand paths, the objects, and (optionally) the
        demonstrated hand paths, the generalised path x̂ and covariance ellipsoids of Σ̂^x at the
        given steps; the motion becomes the scene's animation."""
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
        objects = []
        goal = (self.scene or {}).get("goal", {})
        grasp_tol = float(goal.get("grasp_tolerance", goal.get("tolerance", GRASP_TOLERANCE)))
        for k in active:
            path = f"{name}/objects/{k}"
            self.vis[path].set_object(g.Box([0.02, 0.02, 0.03]), g.MeshLambertMaterial(color=COLORS["object"]))
            objects.append((path, object_path(rep, k, grasp_tol)))
        self._reproductions.append(rep)
        self._objects.append(objects)
        self._animate(rep, objects)

    def _animate(self, rep, objects):
        import meshcat.animation as ma

        T = len(rep.t)
        fps = max(1, int(round((T - 1) / max(rep.t[-1] - rep.t[0], 1e-9))))
        anim = ma.Animation(default_framerate=fps)
        for i in range(T):
            with anim.at_frame(self.vis, i) as frame:
                for path, M in self._poses(rep.theta[i]):
                    frame[path].set_transform(M)
                for path, p in objects:
                    frame[path].set_transform(_translation(p[i] + [0, 0, 0.015]))
        self.vis.set_animation(anim, play=True, repetitions=1)
        self.n_frames = T
        self.fps = fps

    # -------------------------------------------------------------- output
    def save_html(self, path) -> Path:
        """Write the scene and its animation as one standalone HTML page (works offline)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.vis.static_html())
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

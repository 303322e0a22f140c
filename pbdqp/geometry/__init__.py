"""Collision geometry: the obstacles of a scene (primitives), the object a hand holds, the spheres
fitted to a robot's collision meshes, and the closed-form distances between them (the compiled
controller's)."""

from .held import HeldObject, grasp_window
from .shapes import Box, Capsule, Obstacle, Plane, Sphere, obstacle, obstacles_from_scene

__all__ = ["Box", "Capsule", "HeldObject", "Obstacle", "Plane", "Sphere", "grasp_window", "obstacle", "obstacles_from_scene"]

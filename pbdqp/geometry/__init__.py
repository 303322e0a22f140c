"""Collision geometry: the obstacles of a scene (primitives), the spheres fitted to a robot's
collision meshes, and the closed-form distances between them (the compiled controller's)."""

from .shapes import Box, Capsule, Obstacle, Plane, Sphere, obstacle, obstacles_from_scene

__all__ = ["Box", "Capsule", "Obstacle", "Plane", "Sphere", "obstacle", "obstacles_from_scene"]

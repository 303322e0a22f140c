"""Robot kinematics (paper IV-C, J̃ of eq. 6): one description of the kinematic tree read from
pinocchio (:class:`KinematicTree`) and its evaluators — pinocchio for one θ, numpy for a batch, the
compiled kernel, casadi — all built from it; :class:`Robot` ties them to a URDF."""

from .robot import Robot
from .tree import KinematicTree

__all__ = ["Robot", "KinematicTree"]

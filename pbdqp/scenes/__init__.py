"""Task scenes: task folders (``scene.toml`` + ``demos.npz``), the synthetic kinesthetic teacher,
the evaluation of a reproduction against the scene, reports and cost maps (paper VII)."""

from .evaluate import object_path, outcome
from .folders import TaskFolder, available, grasp_points, load, load_scene, tasks_root
from .maps import CostMap, boundary_y, cost_map, selection
from .teacher import mirror_demos, teach, teach_task

__all__ = ["TaskFolder", "available", "grasp_points", "load", "load_scene", "tasks_root", "teach", "teach_task",
           "mirror_demos", "object_path", "outcome", "CostMap", "cost_map", "selection", "boundary_y"]

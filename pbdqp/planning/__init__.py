"""Motion planning around what the learned motion meets: a detour planned in joint space by OMPL
(:func:`detour`), refined under the learned cost by the whole-horizon optimiser."""

from .detour import PLANNERS, detour

__all__ = ["detour", "PLANNERS"]

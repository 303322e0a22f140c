"""How well a skill generalises on its own demonstrations: cross-validation (leave-one-out or K
folds), learning on the others and reproducing each held-out demonstration's context."""

from .folds import Evaluation, Fold, closest_point_distance, evaluate, fold_indices

__all__ = ["Evaluation", "Fold", "closest_point_distance", "evaluate", "fold_indices"]

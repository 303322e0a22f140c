"""Learning a skill from demonstrations (paper IV–V): demonstrations, DTW alignment, PCA latent
spaces, the EM mixtures (GMM, timed BMM, BIC) and the learned skill with its GMR references."""

from .alignment import align, dtw
from .demos import DemoSet
from .latent import PCA, environment_matrix, latent_jacobian
from .mixture import GMM, TimedBMM, select_by_bic
from .model import Reference, Skill, TrajectoryModel, learn

__all__ = ["align", "dtw", "DemoSet", "PCA", "environment_matrix", "latent_jacobian", "GMM", "TimedBMM",
           "select_by_bic", "Reference", "Skill", "TrajectoryModel", "learn"]

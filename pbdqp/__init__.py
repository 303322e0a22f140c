"""pbdqp: robot programming by demonstration with a QP controller weighted by learned inverse covariances.

The public API follows Calinon, Guenter & Billard (IEEE TSMC-B 2007):

- IV-A  demonstrations: :class:`DemoSet`
- IV-B  latent spaces: :class:`PCA`
- IV-C  body and environment constraints: :class:`Robot` (J̃), :func:`latent_jacobian`, :func:`environment_matrix`
- IV-D  temporal alignment: :func:`dtw`, :func:`align`
- V     mixtures: :class:`GMM` (GMR in :meth:`GMM.regress`), :class:`TimedBMM`, :func:`select_by_bic`
- V     skills: :class:`TrajectoryModel`, :class:`Skill`, :func:`learn`
- VI    metric and controller: :func:`imitation_cost`, :func:`reproduce`, :mod:`pbdqp.qp`
- beyond: :func:`reproduce_batch` (many contexts at once), :func:`optimize_trajectory` (whole horizon)
"""

from . import qp
from .alignment import align, dtw
from .demos import DemoSet
from .horizon import casadi_kinematics, optimize_trajectory
from .latent import PCA, environment_matrix, latent_jacobian
from .metric import imitation_cost, precision, targets
from .mixture import GMM, TimedBMM, select_by_bic
from .model import Reference, Skill, TrajectoryModel, learn
from .batch import BatchReproduction, reproduce_batch
from .reproduction import Reproduction, reproduce
from .robot import Robot

__version__ = "0.1.0"

__all__ = [
    "DemoSet", "PCA", "latent_jacobian", "environment_matrix", "dtw", "align", "GMM", "TimedBMM",
    "select_by_bic", "TrajectoryModel", "Reference", "Skill", "learn", "imitation_cost", "precision",
    "targets", "reproduce", "Reproduction", "reproduce_batch", "BatchReproduction", "optimize_trajectory",
    "casadi_kinematics", "Robot", "qp", "__version__",
]

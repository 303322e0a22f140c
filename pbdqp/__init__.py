"""pbdqp: robot programming by demonstration with a QP controller weighted by learned inverse covariances.

The public API follows Calinon, Guenter & Billard (IEEE TSMC-B 2007):

- IV-A  demonstrations: :class:`DemoSet`
- IV-B  latent spaces: :class:`PCA`
- IV-C  body and environment constraints: :class:`Robot` (J̃), :func:`latent_jacobian`, :func:`environment_matrix`
- IV-D  temporal alignment: :func:`dtw`, :func:`align`
- V     mixtures: :class:`GMM` (GMR in :meth:`GMM.regress`), :class:`TimedBMM`, :func:`select_by_bic`
- V     skills: :class:`TrajectoryModel`, :class:`Skill`, :func:`learn`
- VI    metric and controller: :func:`imitation_cost`, :func:`reproduce`, :mod:`pbdqp.qp`
- beyond: :func:`reproduce_batch` (many contexts at once), :func:`optimize_trajectory` (whole horizon),
  :class:`Controller` (the step as a feedback law, one call per tick), :func:`detour` (a planned way
  round an obstacle that blocks the learned motion, refined under the learned cost; :class:`Replay`
  plays such a motion tick by tick), task frames (objects that turn,
  goals given at run time: :attr:`DemoSet.frames` and ``frames=``), :mod:`pbdqp.sim` (MuJoCo check),
  :func:`evaluate` (cross-validation on the demonstrations themselves)

The package is grouped by role: :mod:`pbdqp.learning` (IV–V), :mod:`pbdqp.kinematics` (the robot),
:mod:`pbdqp.geometry` (obstacles, fitted balls, distances), :mod:`pbdqp.qp` (one controller step as a QP), :mod:`pbdqp.control` (rollouts, VI),
:mod:`pbdqp.planning` (detours around obstacles, OMPL),
:mod:`pbdqp.scenes` (task folders, teacher, evaluation, maps; VII), :mod:`pbdqp.evaluation`
(cross-validation on a task's own demonstrations), :mod:`pbdqp.viz` (playback,
figures), :mod:`pbdqp.util` (checks, files, data folders).
"""

import importlib.metadata as _metadata

from . import geometry, qp, scenes
from .control.batch import BatchReproduction, reproduce_batch
from .control.horizon import optimize_trajectory
from .control.metric import imitation_cost, precision, targets
from .control.controller import Controller
from .control.replay import Replay
from .control.reproduction import Reproduction, reproduce
from .evaluation import evaluate
from .errors import DivergenceWarning, ExtrapolationWarning, InfeasibleStepError, PbdqpError, SolverError
from .kinematics.robot import Robot
from .kinematics.symbolic import casadi_kinematics
from .learning.alignment import align, dtw
from .learning.demos import DemoSet
from .learning.latent import PCA, environment_matrix, latent_jacobian
from .learning.mixture import GMM, TimedBMM, select_by_bic
from .learning.model import Reference, Skill, TrajectoryModel, learn
from .planning import detour

try:
    __version__ = _metadata.version("pbdqp")
except _metadata.PackageNotFoundError:  # a source checkout that is not installed
    __version__ = "0+unknown"

__all__ = [
    "DemoSet", "PCA", "latent_jacobian", "environment_matrix", "dtw", "align", "GMM", "TimedBMM",
    "select_by_bic", "TrajectoryModel", "Reference", "Skill", "learn", "imitation_cost", "precision",
    "targets", "reproduce", "Reproduction", "reproduce_batch", "BatchReproduction", "optimize_trajectory",
    "casadi_kinematics", "Robot", "Controller", "detour", "Replay", "qp", "scenes", "geometry", "PbdqpError", "SolverError", "InfeasibleStepError",
    "ExtrapolationWarning", "DivergenceWarning", "evaluate", "__version__",
]


def __getattr__(name):
    if name == "tasks":  # the name of pbdqp.scenes before 0.2
        import warnings

        warnings.warn("pbdqp.tasks is now pbdqp.scenes", DeprecationWarning, stacklevel=2)
        return scenes
    raise AttributeError(f"module 'pbdqp' has no attribute {name!r}")

"""Compiled rollout (numba): the controller for B contexts × T steps in one call.

The same arithmetic as the numpy paths, written as scalar loops and compiled: the tree's compiled
evaluator (:func:`pbdqp.kinematics.compiled.hand_kinematics`), the step's normal equations of
:func:`pbdqp.qp.lagrange.normal_equations` (:func:`step_normal_equations`, tested equal to it), a
Cholesky solve that reports a non-positive pivot instead of taking its square root, and the metric
H of eq. 12. One context runs serially (:func:`rollout_serial`, no parallel launch: no waiting for
a second core under load); a batch spreads its contexts over the cores (threads running the serial kernel, GIL released).
With constraints every step is the dual active-set QP (:mod:`pbdqp.qp.solvers.active_set`).

The modules: :mod:`.algebra` (the step's linear algebra), :mod:`.metric` (H of eq. 12 at a
posture), :mod:`.rows` (the constraints' arrays and rows), :mod:`.rollout` (the compiled rollout
over contexts and steps), :mod:`.launch` (the rollout called from Python, one context or spread
over the cores), :mod:`.tick` (one step from a measured posture).
"""

from .launch import (CLOCK, available, cached_on_disk, compiled_yet, failure, postures_metric, rollout_contexts, skill_arrays,
                     with_extra_tasks)
from .rollout import MAX_ITER
from .rows import constraint_arrays, no_constraints
from .tick import CompiledStep

__all__ = ["CLOCK", "MAX_ITER", "available", "cached_on_disk", "compiled_yet", "failure", "postures_metric", "rollout_contexts",
           "skill_arrays", "with_extra_tasks", "constraint_arrays", "no_constraints", "CompiledStep"]

"""The errors pbdqp raises on purpose, under one root :class:`PbdqpError`.

Bad input is a ``ValueError`` (or ``TypeError`` for a wrong keyword) naming the problem; the
errors here say that a problem was well formed but could not be solved.
"""

from __future__ import annotations


class PbdqpError(Exception):
    """Root of the errors that pbdqp raises on purpose."""


class SolverError(PbdqpError, ValueError):
    """A QP could not be solved (infeasible, or the solver failed); the message names why."""


class NotPositiveDefiniteError(SolverError):
    """A step's normal-equation matrix is not positive definite (its Cholesky factorisation failed)."""


class InfeasibleStepError(SolverError):
    """The constraint set of a controller step is infeasible (or the solver failed at that step)."""


class ExtrapolationWarning(UserWarning):
    """A reproduction's context (object, task frame, start posture) lies outside the demonstrated ones."""


class DivergenceWarning(UserWarning):
    """A reproduction moved away from what the skill learned for many steps in a row."""

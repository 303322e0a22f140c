"""What a task is: (M, c, W) at the step's state, its cost (M u − c)ᵀ W (M u − c).

:class:`Task` is the protocol every task follows (the learned ones of eq. 13 and a user's own):
a ``name`` and ``residual(state)``. :class:`WeightedTask` is the field's form (pink's tasks): an
error e(θ) and its Jacobian ∂e/∂θ, driven to zero at a rate ``gain`` per step, the residual
J S u + gain · e weighted by ``cost``:

    M = J S,  c = −gain · e,  W = Cᵀ C,

with C = cost · I (a scalar), diag(cost) (a vector) or the matrix ``cost`` itself, and a
Levenberg–Marquardt term μ ‖S u‖², μ = lm_damping · ‖C gain e‖², that slows the task only while
its error is large. A step is ½ uᵀ P u + qᵀ u with P = 2 Σ MᵀWM (:class:`pbdqp.qp.StepProblem`):
twice pink's objective ½ Σ ‖C (J Δq + gain e)‖², so both have one minimiser.
"""

from __future__ import annotations

import numpy as np

from ...util.checks import finite_array


class Task:
    """Base class: subclasses implement :meth:`residual`."""

    name = "task"

    def residual(self, state):
        """Return (M, c, W): the residual M u − c and its symmetric positive semidefinite weight."""
        raise NotImplementedError

    def constant_form(self, robot, space):
        """(M (k, n_u), c0 (k,), C (k, n_joints), W (k, k)) when the residual is M u − (c0 − C θ) with
        M, c0, C and W that depend on neither the state nor the step (a posture task, a joint coupling,
        a velocity damping): such a task runs in the compiled rollout beside the learned ones
        (:func:`pbdqp.qp.lagrange.constant_terms`); None (the default): the Python step."""
        return None


def cost_factor(cost, size: int, name: str) -> np.ndarray:
    """The factor C (size, size) of a task's weight W = CᵀC from its ``cost``: a scalar (C = cost · I),
    a vector of ``size`` (diag) or a (size, size) matrix; refused, naming the task, when negative,
    not finite or of another size."""
    C = finite_array(f"{name} cost", cost, ndim=(0, 1, 2))
    if C.ndim < 2 and np.any(C < 0):
        raise ValueError(f"{name}: a cost must be ≥ 0, got {cost!r}")
    if C.ndim == 0:
        return float(C) * np.eye(size)
    if C.ndim == 1:
        if C.shape != (size,):
            raise ValueError(f"{name}: a cost vector must have {size} entries (one per error coordinate), got {C.shape[0]}")
        return np.diag(C)
    if C.shape != (size, size):
        raise ValueError(f"{name}: a cost matrix must be ({size}, {size}), got {C.shape}")
    return C


class WeightedTask(Task):
    """A task of the field: an error e(θ) (k,) and its Jacobian ∂e/∂θ (k, n_joints), the step made
    to satisfy J S u = −gain · e at weight W = CᵀC (module docstring).

    Subclasses implement :meth:`error_and_jacobian`.

    Parameters
    ----------
    cost : float, (k,) or (k, k): C, in the units of 1/[error] (module docstring)
    gain : float in (0, 1], the share of the error a step takes away (1: dead-beat)
    lm_damping : float ≥ 0, unitless: the Levenberg–Marquardt scale μ = lm_damping · ‖C gain e‖²

    Attributes
    ----------
    version : int, how many times an attribute was set (its arrays are read-only: set them anew), but
        those of ``read_every_step``
    """

    name = "weighted"

    def __init__(self, cost=1.0, gain: float = 1.0, lm_damping: float = 0.0):
        gain, lm_damping = float(gain), float(lm_damping)
        if not 0 < gain <= 1:
            raise ValueError(f"{type(self).__name__}: gain must lie in (0, 1], got {gain}")
        if not lm_damping >= 0:
            raise ValueError(f"{type(self).__name__}: lm_damping must be ≥ 0, got {lm_damping}")
        self._factor = {}
        self.cost, self.gain, self.lm_damping = cost, gain, lm_damping

    #: attributes a compiled step reads at every step, whose sets do not count in :attr:`version`
    #: (a frame task's target pose)
    read_every_step: tuple = ()

    def __setattr__(self, name, value):
        """Every attribute set counts in :attr:`version` (a compiled step remakes what it derived from
        the task when it changes), but those of :attr:`read_every_step`; an array is kept as a
        read-only copy, so that it changes only by being set anew (the array given is left as it is)."""
        if isinstance(value, np.ndarray):
            value = value.copy()
            value.setflags(write=False)
        object.__setattr__(self, name, value)
        if name not in self.read_every_step:
            object.__setattr__(self, "version", self.__dict__.get("version", 0) + 1)

    @property
    def cost(self):
        """C of the weight W = CᵀC (a scalar, a vector or a matrix); set anew, the weights follow."""
        return self._cost

    @cost.setter
    def cost(self, value):
        self._cost = value
        self._factor = {}  # the factors and weights of the old cost

    #: the residual's shapes and finiteness hold by construction (:meth:`pbdqp.qp.StepProblem.residuals`
    #: checks a task of one's own): M (k, n_u) from a finite Jacobian, W from a checked cost
    well_formed = True

    def factor(self, size: int) -> np.ndarray:
        """C (size, size) of :func:`cost_factor` (made once per size)."""
        if size not in self._factor:
            C = cost_factor(self.cost_of(size), size, type(self).__name__)
            self._factor[size] = C, C.T @ C
        return self._factor[size][0]

    def cost_of(self, size: int):
        """The ``cost`` for an error of ``size`` coordinates (the task's own; a frame task's position
        part for a position error)."""
        return self.cost

    def weight(self, size: int) -> np.ndarray:
        """W = CᵀC (size, size) (made once per size)."""
        self.factor(size)
        return self._factor[size][1]

    def error_and_jacobian(self, state):
        """(e (k,), ∂e/∂θ (k, n_joints)) at ``state.theta``."""
        raise NotImplementedError

    def affine_error(self, robot):
        """(J (k, n_joints), A (k, n_joints), e0 (k,)) when the error is e(θ) = A θ − e0 with the constant
        Jacobian J (J = A for an error of the posture; a velocity task's e is 0 with J = I), else None."""
        return None

    def constant_form(self, robot, space):
        """:meth:`Task.constant_form` from :meth:`affine_error`: M = J S, c0 = gain · e0, C = gain · A
        (the residual J S u + gain (A θ − e0)); None with a Levenberg–Marquardt term (it moves with e)."""
        affine = None if self.lm_damping > 0 else self.affine_error(robot)
        if affine is None:
            return None
        J, A, e0 = affine
        return J @ space.S, self.gain * e0, self.gain * A, self.weight(len(e0))

    def residual(self, state):
        e, J = self.error_and_jacobian(state)
        k = len(e)
        W = self.weight(k)
        M = J if state.space.identity else J @ state.S
        c = -self.gain * e
        if self.lm_damping > 0:  # μ ‖S u‖², the joints' motion Δθ = S u
            Ce = self.factor(k) @ c
            mu = self.lm_damping * float(Ce @ Ce)
            n = state.S.shape[0]
            M = np.concatenate([M, state.S])
            c = np.concatenate([c, np.zeros(n)])
            Wl = np.zeros((k + n, k + n))
            Wl[:k, :k] = W
            Wl.reshape(-1)[k * (k + n) + k::k + n + 1] = mu  # the diagonal of the lower block
            W = Wl
        return M, c, W

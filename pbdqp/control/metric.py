"""The imitation metric (paper VI-A, VI-B, eqs. 12–13) with W = Σ̂⁻¹.

:func:`targets` turns a learned skill into what the metric and the controller need at every time
step: the generalised latent trajectories ξ̂ and the bounded weights W = Σ̂⁻¹ of θ, x and y, the PCA
bases A and means, and A^z of eq. 7. They depend only on t, so they are computed once per skill.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..util.checks import finite_array
from ..learning.latent import environment_matrix

#: Upper bound on the eigenvalues of W = Σ̂⁻¹ (Σ̂'s eigenvalues are floored at its inverse).
MAX_PRECISION = 1e10


def precision(cov: np.ndarray, max_precision: float = MAX_PRECISION) -> np.ndarray:
    """W = Σ̂⁻¹ for (..., D, D) symmetric covariances, with eigenvalues of W bounded by ``max_precision``.

    Σ̂'s eigenvalues are floored at 1 / max_precision before inversion, so a covariance that the
    demonstrations made (numerically) singular gives a large but finite weight, never inf or NaN.
    """
    cov = np.asarray(cov, dtype=float)
    if cov.shape[-1] == 0:
        return cov.copy()
    w, V = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    w = np.maximum(w, 1.0 / max_precision)
    return (V / w[..., None, :]) @ np.swapaxes(V, -1, -2)


@dataclass(frozen=True, eq=False)
class Targets:
    """Per-step targets of a skill (T steps).

    Attributes
    ----------
    xi_hat : dict name → (T, D) generalised latent trajectory ξ̂
    W : dict name → (T, D, D) weights W = Σ̂⁻¹
    A : dict name → (d, D) PCA bases; mean : dict name → (d,) PCA means
    Az : (D_y, D_x) A^z = A^y⁺ A^x (eq. 7)
    """

    xi_hat: dict
    W: dict
    A: dict
    mean: dict
    Az: np.ndarray
    max_precision: float

    @property
    def T(self) -> int:
        """Number of time steps."""
        return self.xi_hat["theta"].shape[0]

    def latent(self, theta, x, o) -> dict:
        """ξ = Aᵀ(v − v̄) of θ (..., n_joints), x and y = x − o (..., 3 n_hands): name → (..., D)."""
        return {"theta": (theta - self.mean["theta"]) @ self.A["theta"], "x": (x - self.mean["x"]) @ self.A["x"],
                "y": (x - o - self.mean["y"]) @ self.A["y"]}


def targets(skill, max_precision: float = MAX_PRECISION) -> Targets:
    """The :class:`Targets` of a skill (cached on the skill per ``max_precision``)."""
    cache = skill.__dict__.setdefault("_targets", {})
    if max_precision not in cache:
        xi_hat, W, A, mean = {}, {}, {}, {}
        for name in ("theta", "x", "y"):
            ref = skill.reference(name)
            xi_hat[name] = ref.latent_mean
            W[name] = precision(ref.latent_cov, max_precision)
            A[name] = skill.models[name].pca.A
            mean[name] = skill.models[name].pca.mean
        cache[max_precision] = Targets(xi_hat, W, A, mean, environment_matrix(A["y"], A["x"]), max_precision)
    return cache[max_precision]


def quadratic_cost(residuals, weights) -> np.ndarray:
    """Σ_v r_vᵀ W_v r_v over the variables of eq. 12, for residuals r_v (..., D_v) and weights W_v
    (..., D_v, D_v) broadcast against each other: returns (...)."""
    return sum(((r[..., None, :] @ W)[..., 0, :] * r).sum(axis=-1) for r, W in zip(residuals, weights))


def step_costs(tg: Targets, theta: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """H_j of eq. 12 for trajectories θ (..., T, n_joints), x and y (..., T, 3 n_hands) against the
    targets ``tg``; leading batch axes are kept: returns (..., T)."""
    xi = tg.latent(theta, x, x - y)
    names = ("theta", "x", "y")
    return quadratic_cost([xi[k] - tg.xi_hat[k] for k in names], [tg.W[k] for k in names])


def imitation_cost(skill, theta, x, y, max_precision: float = MAX_PRECISION):
    """The metric H of eq. 12 at every time step, and its mean.

    H_j = Σ_{v ∈ θ, x, y} (ξ^v_j − ξ̂^v_j)ᵀ W^v_j (ξ^v_j − ξ̂^v_j), with ξ^v = A^vᵀ (v − v̄) the
    candidate trajectory projected on the skill's latent space and W^v_j = Σ̂^v_j⁻¹.

    Parameters
    ----------
    skill : Skill
    theta : (T, n_joints) radians; x : (T, 3 n_hands) metres; y : (T, 3 n_hands) metres (x − o)

    Returns
    -------
    H : (T,) dimensionless
    mean : float, the mean of H over the T steps
    """
    tg = targets(skill, max_precision)
    checked = []
    for name, value in (("theta", theta), ("x", x), ("y", y)):
        value = finite_array(name, value, ndim=2)
        if value.shape != (tg.T, tg.A[name].shape[0]):
            raise ValueError(f"{name} must have shape ({tg.T}, {tg.A[name].shape[0]}), got {value.shape}")
        checked.append(value)
    H = step_costs(tg, *checked)
    return H, float(H.mean())

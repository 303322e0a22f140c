"""Latent spaces (paper IV-B, IV-C): PCA per variable set, latent Jacobian (eq. 6), A^z (eq. 7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..util.checks import finite_array

#: total variance below this (relative to the squared data scale, or absolute) counts as constant.
CONSTANT_TOLERANCE = 1e-20


@dataclass(frozen=True, eq=False)
class PCA:
    """Principal component analysis of one variable set (eq. 2: X − X̄ = A ξ).

    Attributes
    ----------
    mean : (d,) the mean X̄
    A : (d, D) orthonormal columns (eigenvectors of the covariance), D ≥ 0
    eigenvalues : (d,) covariance eigenvalues, descending
    explained : (d,) cumulative fraction of the variance of the first 1..d components
    """

    mean: np.ndarray
    A: np.ndarray
    eigenvalues: np.ndarray
    explained: np.ndarray

    @classmethod
    def fit(cls, X, variance: float = 0.98, n_components: int | None = None, length: float | None = None) -> "PCA":
        """Fit on X (N, d); keep the fewest components whose eigenvalues cover ≥ ``variance`` (IV-B),
        and, when ``length`` is given, more until the part dropped is at most ``length`` in RMS
        (√ of the dropped eigenvalues, X's units): the relative rule alone drops centimetres of the
        motion of a large robot.

        A variable set that never changes (zero total variance) gets D = 0: ``A`` has shape (d, 0),
        and ``project`` returns (N, 0).
        """
        X = finite_array("X", X, ndim=2)
        if X.shape[0] < 2:
            raise ValueError(f"PCA needs at least 2 points, got {X.shape[0]}")
        if not 0 < variance <= 1:
            raise ValueError(f"variance must be in (0, 1], got {variance}")
        mean = X.mean(axis=0)
        Xc = X - mean
        cov = Xc.T @ Xc / (X.shape[0] - 1)
        w, V = np.linalg.eigh(cov)
        order = np.argsort(w)[::-1]
        w, V = np.clip(w[order], 0.0, None), V[:, order]
        # a deterministic sign: the largest entry of each eigenvector is positive
        signs = np.sign(V[np.argmax(np.abs(V), axis=0), np.arange(V.shape[1])])
        V = V * np.where(signs == 0, 1.0, signs)
        total = w.sum()
        scale = max(1.0, float(np.max(np.abs(mean)))) ** 2
        if total <= CONSTANT_TOLERANCE * scale:
            return cls(mean, np.zeros((X.shape[1], 0)), w, np.ones_like(w))
        explained = np.cumsum(w) / total
        if n_components is None:
            D = int(np.searchsorted(explained, variance - 1e-12) + 1)
            if length is not None:
                if not length >= 0:
                    raise ValueError(f"length must be ≥ 0, got {length}")
                dropped = np.concatenate([[total], total - np.cumsum(w)])  # dropped[D] = Σ_{i ≥ D} w_i
                while D < len(w) and dropped[D] > length ** 2:
                    D += 1
        else:
            D = int(n_components)
        D = min(D, int(np.count_nonzero(w > total * 1e-14)), X.shape[1])
        return cls(mean, V[:, :D].copy(), w, explained)

    @property
    def n_components(self) -> int:
        """D, the latent dimension."""
        return self.A.shape[1]

    def project(self, X) -> np.ndarray:
        """ξ = Aᵀ (X − X̄), for X (..., d) → (..., D)."""
        return (np.asarray(X) - self.mean) @ self.A

    def reconstruct(self, Z) -> np.ndarray:
        """X = A ξ + X̄, for ξ (..., D) → (..., d)."""
        return np.asarray(Z) @ self.A.T + self.mean


def latent_jacobian(J_tilde: np.ndarray, A_theta, A_x: np.ndarray) -> np.ndarray:
    """J = A^x⁺ J̃(θ) A^θ (eq. 6); A^x has orthonormal columns, so A^x⁺ = A^xᵀ.

    Parameters
    ----------
    J_tilde : (..., d_x, d_θ) data-space Jacobian at θ = A^θ ξ^θ + θ̄, metres per radian
    A_theta : (d_θ, D_θ) the input map of the latent joint space, or None for the joint space
        itself (J = A^xᵀ J̃, the unknown is θ̇)
    A_x : (d_x, D_x)

    Returns
    -------
    (..., D_x, D_θ), or (..., D_x, d_θ) when ``A_theta`` is None
    """
    J = A_x.T @ J_tilde
    return J if A_theta is None else J @ A_theta


def environment_matrix(A_y: np.ndarray, A_x: np.ndarray) -> np.ndarray:
    """A^z = A^y⁺ A^x (eq. 7), shape (D_y, D_x)."""
    return A_y.T @ A_x

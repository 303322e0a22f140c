"""Rotations as rotation vectors: the exponential and logarithm of SO(3) and their Jacobians.

A hand's orientation R is written φ = log(R_refᵀ R) (radians, the rotation vector relative to a
reference orientation R_ref), so that it can be averaged, projected (PCA) and weighted like a
position. With R = R_ref Exp(φ) and the hand's angular velocity ω in world axes,

    R_refᵀ ω = J_l(φ) φ̇,   so   φ̇ = J_l(φ)⁻¹ R_refᵀ ω,

J_l the left Jacobian of SO(3) (Barfoot, *State Estimation for Robotics*, 2017, eq. 7.77).
Every function takes one vector (3,) / matrix (3, 3) or a batch (..., 3) / (..., 3, 3).
"""

from __future__ import annotations

import numpy as np

#: below this angle (radians) the series forms are used
SMALL = 1e-6


def hat(v) -> np.ndarray:
    """[v]ₓ (..., 3, 3) of vectors v (..., 3): [v]ₓ w = v × w."""
    v = np.asarray(v, float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


def _terms(phi):
    """(angle a (..., 1, 1), [φ]ₓ, where a is below :data:`SMALL`, a safe divisor) of vectors φ."""
    phi = np.asarray(phi, float)
    a = np.linalg.norm(phi, axis=-1)[..., None, None]
    small = a < SMALL
    return a, hat(phi), small, np.where(small, 1.0, a)


def exp(phi) -> np.ndarray:
    """Exp(φ) (..., 3, 3): the rotation by ‖φ‖ radians about φ/‖φ‖ (Rodrigues)."""
    a, K, small, safe = _terms(phi)
    A = np.where(small, 1.0 - a ** 2 / 6.0, np.sin(safe) / safe)
    B = np.where(small, 0.5 - a ** 2 / 24.0, (1.0 - np.cos(safe)) / safe ** 2)
    return np.eye(3) + A * K + B * (K @ K)


def log(R) -> np.ndarray:
    """Log(R) (..., 3): the rotation vector of rotation matrices R (..., 3, 3), ‖φ‖ ≤ π.

    Near π (a half turn, where the vector's sign is ambiguous) the axis is read from the symmetric
    part of R; the result then has ‖φ‖ = π up to round-off."""
    R = np.asarray(R, float)
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    a = np.arccos(cos)
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    sin = np.sin(a)
    small = a < SMALL
    near_pi = np.pi - a < 1e-4
    scale = np.where(small, 0.5 + a ** 2 / 12.0, a / (2.0 * np.where(small | near_pi, 1.0, sin)))
    phi = scale[..., None] * w
    if np.any(near_pi):
        # the symmetric part of R is cos a I + (1 − cos a) n nᵀ: its column of largest diagonal gives n
        S = 0.5 * (R + np.swapaxes(R, -1, -2)) - cos[..., None, None] * np.eye(3)
        idx = np.argmax(np.diagonal(S, axis1=-2, axis2=-1), axis=-1)
        n = np.take_along_axis(S, np.broadcast_to(idx[..., None, None], S.shape[:-1] + (1,)), axis=-1)[..., 0]
        with np.errstate(invalid="ignore", divide="ignore"):  # rows away from π are not used
            n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        n = np.where(np.sum(n * w, axis=-1, keepdims=True) < 0, -n, n)  # the sign the skew part gives
        phi = np.where(near_pi[..., None], a[..., None] * n, phi)
    return phi


def left_jacobian(phi) -> np.ndarray:
    """J_l(φ) (..., 3, 3) = I + (1 − cos a)/a² [φ]ₓ + (a − sin a)/a³ [φ]ₓ²."""
    a, K, small, safe = _terms(phi)
    B = np.where(small, 0.5 - a ** 2 / 24.0, (1.0 - np.cos(safe)) / safe ** 2)
    C = np.where(small, 1.0 / 6.0 - a ** 2 / 120.0, (safe - np.sin(safe)) / safe ** 3)
    return np.eye(3) + B * K + C * (K @ K)


def left_jacobian_inverse(phi) -> np.ndarray:
    """J_l(φ)⁻¹ (..., 3, 3) = I − ½[φ]ₓ + (1/a² − (1 + cos a)/(2 a sin a)) [φ]ₓ² (‖φ‖ < π)."""
    a, K, small, safe = _terms(phi)
    D = np.where(small, 1.0 / 12.0 + a ** 2 / 720.0, 1.0 / safe ** 2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe)))
    return np.eye(3) - 0.5 * K + D * (K @ K)


def coordinates(R, reference, length: float, Jw=None):
    """The orientation coordinates of hands held in orientation, and their Jacobian rows.

    x_φ = L φ with φ = Log(R_refᵀ R) (the rotation vector relative to the reference orientation),
    and ẋ_φ = L J_l(φ)⁻¹ R_refᵀ ω (ω = Jw θ̇ in world axes, pinocchio's LOCAL_WORLD_ALIGNED angular
    rows). The length L (metres per radian) puts the coordinates in metres beside the positions.

    Parameters
    ----------
    R : (..., m, 3, 3) hand rotations, world ← hand
    reference : (m, 3, 3) reference rotations, world ← reference
    length : float, metres per radian
    Jw : (..., m, 3, n_joints) angular rows, optional

    Returns
    -------
    x_phi : (..., 3 m) metres; J_phi : (..., 3 m, n_joints) metres per radian (None without ``Jw``)
    """
    phi = log(np.swapaxes(reference, -1, -2) @ R)
    x_phi = (length * phi).reshape(phi.shape[:-2] + (-1,))
    if Jw is None:
        return x_phi, None
    rows = length * left_jacobian_inverse(phi) @ np.swapaxes(reference, -1, -2) @ Jw
    return x_phi, rows.reshape(rows.shape[:-3] + (-1, rows.shape[-1]))


def rotations(x_phi, reference, length: float) -> np.ndarray:
    """The hand rotations (..., m, 3, 3) of orientation coordinates x_φ (..., 3 m) (the inverse of
    :func:`coordinates`): R = R_ref Exp(x_φ / L)."""
    x_phi = np.asarray(x_phi, float)
    phi = x_phi.reshape(x_phi.shape[:-1] + (-1, 3)) / length
    return reference @ exp(phi)


def angle(R_a, R_b) -> np.ndarray:
    """The angle (radians) of the rotation between R_a and R_b (..., 3, 3): ‖Log(R_aᵀ R_b)‖."""
    R = np.swapaxes(R_a, -1, -2) @ R_b
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    # atan2(sin, cos) with sin a = ‖skew part‖ / 2: exact to round-off at 0 and at π, where arccos
    # alone loses half the digits (1e-8 rad)
    return np.arctan2(np.linalg.norm(w, axis=-1) / 2.0, c)

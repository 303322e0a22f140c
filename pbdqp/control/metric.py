"""The imitation metric (paper VI-A, VI-B, eqs. 12–13) with W = Σ̂⁻¹.

:func:`targets` turns a learned skill into what the metric and the controller need at every time
step: the generalised latent trajectories ξ̂ and the bounded weights W = Σ̂⁻¹ of θ, x and y, the PCA
bases A and means, and A^z of eq. 7. They depend only on t, so they are computed once per skill.

For a task-parameterized skill, y stacks the hands seen from every task frame (P frames: 3 n_hands·P
coordinates), with a block-diagonal basis and block-diagonal weights (one block per frame: the
product of the frames' Gaussians). :meth:`Targets.posed` maps every block through its frame's
rotation, so that y = [x − p_f, per frame] in world axes, and the controller is the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..util.checks import finite_array
from ..learning.frames import rotate_hands
from ..learning.latent import environment_matrix
from ..util.derived import derived_of

if TYPE_CHECKING:
    from ..learning.model import Skill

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
    Az : (D_y, D_x) A^z = A^y⁺ E A^x (eq. 7; E stacks the identity once per frame)
    n_frames : P, the task frames y is taken in (1: the paper's object)
    rotations : (P, 3, 3), the frames' rotations the y basis is posed in (identities: as learned)
    """

    xi_hat: dict
    W: dict
    A: dict
    mean: dict
    Az: np.ndarray
    max_precision: float
    n_frames: int = 1
    rotations: np.ndarray | None = None

    @property
    def T(self) -> int:
        """Number of time steps."""
        return self.xi_hat["theta"].shape[0]

    def y(self, x, o) -> np.ndarray:
        """y = E x − o (..., 3 n_hands · P) of hand positions x (..., 3 n_hands): x once per frame,
        less o, the frames' origins for each hand (:class:`pbdqp.control.context.Contexts`; the
        object's o for the paper's skill, y = x − o)."""
        return (np.tile(x, self.n_frames) if self.n_frames > 1 else x) - o

    def latent(self, theta, x, o) -> dict:
        """ξ = Aᵀ(v − v̄) of θ (..., n_joints), x (..., 3 n_hands) and y = :meth:`y` (x, o): name → (..., D)."""
        return {"theta": (theta - self.mean["theta"]) @ self.A["theta"], "x": (x - self.mean["x"]) @ self.A["x"],
                "y": (self.y(x, o) - self.mean["y"]) @ self.A["y"]}

    def at(self, phases) -> "Targets":
        """These targets at the fractional steps ``phases`` (N,) (a skill step each, 0 … T − 1): ξ̂ and
        W interpolated linearly between the whole steps around each (rows at whole steps are the
        steps' own). The targets a reproduction paced by :mod:`pbdqp.control.phase` had at each of
        its N postures."""
        s = np.clip(np.asarray(phases, float), 0.0, self.T - 1)
        k = np.minimum(s.astype(int), self.T - 1)
        a = np.where(k < self.T - 1, s - k, 0.0)
        nxt = np.minimum(k + 1, self.T - 1)

        def rows(v):
            w = a.reshape((-1,) + (1,) * (v.ndim - 1))
            return np.where(w == 0.0, v[k], (1.0 - w) * v[k] + w * v[nxt])
        out = Targets({n: rows(v) for n, v in self.xi_hat.items()}, {n: rows(v) for n, v in self.W.items()}, self.A, self.mean,
                      self.Az, self.max_precision, self.n_frames, self.rotations)
        return out

    def posed(self, rotations) -> "Targets":
        """These targets with every frame's block of the y basis and mean turned by that frame's
        rotation (P, 3, 3): ξ_f = A_fᵀ(R_fᵀ(x − p_f) − ȳ_f) = (R_f A_f)ᵀ(x − p_f − R_f ȳ_f). The
        weights and ξ̂ stay (they live in the frames); A^z follows. Made once per rotations."""
        R = np.asarray(rotations, float).reshape(self.n_frames, 3, 3)
        key = R.tobytes()
        if self.rotations is not None:  # already posed so (compared as bytes: the cheap test of every call)
            own = self.__dict__.get("_rotations_key")
            if own is None:
                own = self.__dict__["_rotations_key"] = np.ascontiguousarray(self.rotations, float).tobytes()
            if key == own or np.array_equal(R, self.rotations):
                return self
        base = self.__dict__.get("_unposed", self)
        cache = base.__dict__.setdefault("_posed", {})
        if key not in cache:
            d = base.A["y"].shape[0] // self.n_frames
            A_y, mean_y = base.A["y"].copy(), base.mean["y"].copy()
            for f in range(self.n_frames):
                rows = slice(f * d, (f + 1) * d)
                A_y[rows] = rotate_hands(R[f], base.A["y"][rows])
                mean_y[rows] = rotate_hands(R[f], base.mean["y"][rows])
            A, mean = dict(base.A, y=A_y), dict(base.mean, y=mean_y)
            posed = Targets(base.xi_hat, base.W, A, mean, environment_matrix(A_y, stack_frames(A["x"], self.n_frames)),
                            base.max_precision, self.n_frames, R)
            posed.__dict__["_unposed"] = base
            cache[key] = posed
        return cache[key]


def stack_frames(v, n_frames: int) -> np.ndarray:
    """E v: the rows of v (3 n_hands, ...) repeated once per frame (3 n_hands · P, ...)."""
    return np.concatenate([v] * n_frames, axis=0) if n_frames > 1 else v


def block_diagonal(blocks) -> np.ndarray:
    """The block-diagonal matrices (T, ΣD, ΣD) of per-step blocks (T, D_f, D_f)."""
    T = blocks[0].shape[0]
    size = sum(b.shape[-1] for b in blocks)
    out = np.zeros((T, size, size))
    k = 0
    for b in blocks:
        D = b.shape[-1]
        out[:, k:k + D, k:k + D] = b
        k += D
    return out


def targets(skill: Skill, max_precision: float = MAX_PRECISION) -> Targets:
    """The :class:`Targets` of a skill (cached beside the skill per ``max_precision``), in the
    frames as learned (unposed; see :meth:`Targets.posed`): :func:`targets_of` its references."""
    cache = derived_of(skill).setdefault("_targets", {})
    if max_precision not in cache:
        cache[max_precision] = targets_of(skill.references(), skill.frame_models, max_precision)
    return cache[max_precision]


def targets_of(references: dict, frames, max_precision: float = MAX_PRECISION) -> Targets:
    """The :class:`Targets` of a skill's references (:meth:`pbdqp.Skill.references`; ``frames`` its
    frames' names in order), weights W = Σ̂⁻¹ of at most ``max_precision`` (:func:`precision`)."""
    xi_hat, W, A, mean = {}, {}, {}, {}
    for name in ("theta", "x"):
        ref, pca = references[name]
        xi_hat[name] = ref.latent_mean
        W[name] = precision(ref.latent_cov, max_precision)
        A[name] = pca.A
        mean[name] = pca.mean
    refs = [references[name][0] for name in frames]  # y: the hands seen from each frame, one block per frame
    pcas = [references[name][1] for name in frames]
    xi_hat["y"] = np.concatenate([r.latent_mean for r in refs], axis=1)
    W["y"] = block_diagonal([precision(r.latent_cov, max_precision) for r in refs])
    d, widths = pcas[0].A.shape[0], [p.A.shape[1] for p in pcas]
    A["y"] = np.zeros((d * len(frames), sum(widths)))
    for f, (p, start) in enumerate(zip(pcas, np.cumsum([0] + widths[:-1]))):
        A["y"][f * d:(f + 1) * d, start:start + p.A.shape[1]] = p.A
    mean["y"] = np.concatenate([p.mean for p in pcas])
    P = len(frames)
    return Targets(xi_hat, W, A, mean, environment_matrix(A["y"], stack_frames(A["x"], P)), max_precision, P,
                   np.tile(np.eye(3), (P, 1, 1)))


def quadratic_cost(residuals, weights) -> np.ndarray:
    """Σ_v r_vᵀ W_v r_v over the variables of eq. 12, for residuals r_v (..., D_v) and weights W_v
    (..., D_v, D_v) broadcast against each other: returns (...)."""
    return sum(((r[..., None, :] @ W)[..., 0, :] * r).sum(axis=-1) for r, W in zip(residuals, weights))


def step_costs(tg: Targets, theta: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """H_j of eq. 12 for trajectories θ (..., T, n_joints), x (..., T, 3 n_hands) and y (..., T,
    3 n_hands · P) against the targets ``tg``; leading batch axes are kept: returns (..., T).
    y is in the axes of ``tg``: x − o for the paper's skill; for a task-parameterized one, the
    hands seen from each frame with unposed targets, or x − p_f per frame with posed ones."""
    names = ("theta", "x", "y")
    xi = {"theta": (theta - tg.mean["theta"]) @ tg.A["theta"], "x": (x - tg.mean["x"]) @ tg.A["x"],
          "y": (y - tg.mean["y"]) @ tg.A["y"]}
    return quadratic_cost([xi[k] - tg.xi_hat[k] for k in names], [tg.W[k] for k in names])


def imitation_cost(skill: Skill, theta: ArrayLike, x: ArrayLike, y: ArrayLike,
                   max_precision: float = MAX_PRECISION) -> np.ndarray:
    """The metric H of eq. 12 at every time step, and its mean.

    H_j = Σ_{v ∈ θ, x, y} (ξ^v_j − ξ̂^v_j)ᵀ W^v_j (ξ^v_j − ξ̂^v_j), with ξ^v = A^vᵀ (v − v̄) the
    candidate trajectory projected on the skill's latent space and W^v_j = Σ̂^v_j⁻¹.

    Parameters
    ----------
    skill : Skill
    theta : (T, n_joints) radians; x : (T, 3 n_hands) metres; y : (T, 3 n_hands) metres (x − o),
        or for a task-parameterized skill (T, 3 n_hands · P): the hands seen from each frame
        (:attr:`Reproduction.y`)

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

"""Mixture models (paper V): one EM engine for a GMM (V-A) and a time-encoded Bernoulli mixture (V-B),
BIC model selection (V-C) and Gaussian mixture regression (V-D).

The EM engine (:func:`expectation_maximization`) is written once; a mixture family supplies its
per-component log densities, its M-step and its k-means initialisation. Responsibilities are
computed with log-sum-exp throughout.

Degenerate cases, on purpose:
- every covariance gets ``reg`` added to its diagonal at every M-step (the floor), as scikit-learn's
  ``reg_covar`` does;
- a component that collapses (its responsibility mass falls below :data:`MIN_MASS` points) is
  re-seeded at the data point the mixture explains worst: that point's responsibility is given
  wholly to the collapsed component and the M-step is redone (the component restarts as a narrow
  Gaussian there, its covariance held up by the floor, its prior one point); the number of
  re-seeds is kept in ``n_reseeds``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..util.checks import finite_array

MIN_MASS = 1e-3
LOG_2PI = np.log(2.0 * np.pi)


def logsumexp(a: np.ndarray, axis: int = -1, keepdims: bool = False) -> np.ndarray:
    """log Σ exp(a) along ``axis``, stable for very negative entries (all −inf gives −inf)."""
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    out = np.log(np.sum(np.exp(a - m), axis=axis, keepdims=True)) + m
    return out if keepdims else np.squeeze(out, axis=axis)


# ---------------------------------------------------------------------------- k-means
def kmeans(X: np.ndarray, K: int, rng: np.random.Generator, n_init: int = 1, max_iter: int = 300):
    """Lloyd's k-means from greedy k-means++ seedings (2 + ⌊ln K⌋ candidates per centre); the best
    (lowest inertia) of ``n_init`` seedings. Returns labels (N,)."""
    best_labels, best_inertia = None, np.inf
    sq = (X ** 2).sum(1)
    trials = 2 + int(np.log(K))
    for _ in range(n_init):
        first = rng.integers(len(X))
        C = [X[first]]
        d2 = ((X - X[first]) ** 2).sum(1)
        for _ in range(1, K):
            total = d2.sum()
            if total > 0:
                cand = rng.choice(len(X), size=trials, p=d2 / total)
            else:
                cand = rng.integers(len(X), size=trials)
            cd2 = np.minimum(d2[None, :], ((X[None, :, :] - X[cand][:, None, :]) ** 2).sum(2))
            pick = int(np.argmin(cd2.sum(1)))
            C.append(X[cand[pick]])
            d2 = cd2[pick]
        C = np.array(C)
        labels = None
        for _ in range(max_iter):
            D2 = sq[:, None] - 2 * X @ C.T + (C ** 2).sum(1)[None]
            new = D2.argmin(1)
            if labels is not None and np.array_equal(new, labels):
                break
            labels = new
            counts = np.bincount(labels, minlength=K)
            sums = np.zeros_like(C)
            np.add.at(sums, labels, X)
            filled = counts > 0
            C[filled] = sums[filled] / counts[filled, None]
        inertia = ((X - C[labels]) ** 2).sum()
        if inertia < best_inertia:
            best_labels, best_inertia = labels, inertia
    return best_labels


def labels_to_responsibilities(labels: np.ndarray, K: int) -> np.ndarray:
    """Hard responsibilities (N, K): one 1 per row at its label (a k-means start for EM)."""
    resp = np.zeros((len(labels), K))
    resp[np.arange(len(labels)), labels] = 1.0
    return resp


# ---------------------------------------------------------------------------- EM engine
@dataclass
class EMResult:
    params: dict
    log_likelihood: float
    n_iter: int
    converged: bool
    n_reseeds: int = 0
    history: list = field(default_factory=list)


def expectation_maximization(family, data: tuple, resp0: np.ndarray, max_iter: int, tol: float) -> EMResult:
    """Run EM from initial responsibilities ``resp0`` (N, K).

    ``family`` provides ``m_step(data, resp) -> params`` and ``log_joint(data, params) -> (N, K)``
    (log π_k + log p(x | k)). A component whose responsibility mass falls below :data:`MIN_MASS` is
    re-seeded (module docstring) through these two hooks alone.
    Stops when the mean log-likelihood changes by less than ``tol`` (monotone increase).
    """
    N = resp0.shape[0]
    params = family.m_step(data, resp0)
    prev = -np.inf
    history, reseeds, converged = [], 0, False
    n_iter = 0
    for n_iter in range(1, max_iter + 1):
        log_joint = family.log_joint(data, params)
        log_norm = logsumexp(log_joint, axis=1)
        ll = float(log_norm.sum())
        history.append(ll)
        resp = np.exp(log_joint - log_norm[:, None])
        mass = resp.sum(0)
        collapsed = np.flatnonzero(mass < MIN_MASS)
        if collapsed.size and n_iter < max_iter:
            for k in collapsed:
                worst = int(np.argmin(log_norm))
                resp[worst] = 0.0
                resp[worst, k] = 1.0
                reseeds += 1
            params = family.m_step(data, resp)
            prev = -np.inf
            continue
        if abs(ll - prev) < tol * N:
            converged = True
            break
        prev = ll
        params = family.m_step(data, resp)
    ll = float(logsumexp(family.log_joint(data, params), axis=1).sum())
    return EMResult(params, ll, n_iter, converged, reseeds, history)


# ---------------------------------------------------------------------------- Gaussian family
def gaussian_log_pdf(X: np.ndarray, means: np.ndarray, covariances: np.ndarray, XT: np.ndarray | None = None) -> np.ndarray:
    """log N(x_n; μ_k, Σ_k) for X (N, D), means (K, D), covariances (K, D, D) → (N, K); ``XT`` (D, N)
    is X transposed, C-contiguous, when the caller keeps it (EM's data).

    With Σ_k = L_k L_kᵀ: z = L_k⁻¹ (x − μ_k), log N = −½ (D log 2π + log |Σ_k| + zᵀz). The differences
    are formed as (K, D, N), the points along the contiguous axis: numpy broadcasts μ_k over N points
    there at the speed of a plain subtraction, where (K, N, D) with D ≈ 10 innermost was 2–3 times
    slower (and so was each reduction over D)."""
    XT = np.ascontiguousarray(X.T) if XT is None else XT
    L = np.linalg.cholesky(covariances)
    Linv = np.linalg.inv(L)
    z = Linv @ (XT[None] - means[:, :, None])  # (K, D, N)
    maha = np.einsum("kdn,kdn->kn", z, z)
    logdet = 2 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1)
    return (-0.5 * (X.shape[1] * LOG_2PI + logdet[:, None] + maha)).T


class GaussianFamily:
    """The EM hooks of a full-covariance Gaussian mixture (V-A), for :func:`expectation_maximization`.

    ``m_step(data, resp)``: data = :meth:`data` of X (N, d), resp (N, K) → {"priors" (K,), "means"
    (K, d), "covariances" (K, d, d)}, each covariance floored by ``reg`` on its diagonal (absolute,
    X's units²). ``log_joint(data, params)`` → (N, K) log π_k + log N(x | μ_k, Σ_k).
    """

    def __init__(self, reg: float):
        self.reg = reg

    @staticmethod
    def data(X, XT=None) -> tuple:
        """EM's data: X (N, d) and its transpose (d, N), C-contiguous, made once for every iteration
        (:func:`gaussian_log_pdf`); ``(X,)`` alone is taken too (its transpose made at each call)."""
        return X, np.ascontiguousarray(X.T) if XT is None else XT

    def m_step(self, data, resp):
        X, XT = self.data(*data)
        mass = resp.sum(0) + 10 * np.finfo(float).eps
        means = resp.T @ X / mass[:, None]
        diff = XT[None] - means[:, :, None]  # (K, d, N): the points along the contiguous axis
        cov = (diff * resp.T[:, None, :]) @ np.transpose(diff, (0, 2, 1)) / mass[:, None, None]
        cov += np.diag(np.broadcast_to(self.reg, (X.shape[1],)))
        return {"priors": mass / mass.sum(), "means": means, "covariances": cov}

    def log_joint(self, data, params):
        X, XT = self.data(*data)
        return np.log(params["priors"]) + gaussian_log_pdf(X, params["means"], params["covariances"], XT)


# ---------------------------------------------------------------------------- GMM
def _check_components(n_components, n_points: int, n_distinct: int) -> int:
    if int(n_components) != n_components or n_components < 1:
        raise ValueError(f"n_components must be a positive integer, got {n_components}")
    K = int(n_components)
    if K > n_distinct:
        raise ValueError(f"K = {K} components is more than the data supports ({n_distinct} distinct points of {n_points})")
    return K


class GMM:
    """Gaussian mixture model with full covariances (eq. 9).

    Parameters
    ----------
    priors : (K,) π_k, summing to 1
    means : (K, D) μ_k
    covariances : (K, D, D) Σ_k, symmetric positive definite
    """

    def __init__(self, priors, means, covariances):
        self.priors = finite_array("priors", priors, ndim=1)
        self.means = finite_array("means", means, ndim=2)
        self.covariances = finite_array("covariances", covariances, ndim=3)
        K, D = self.means.shape
        if self.priors.shape != (K,) or self.covariances.shape != (K, D, D):
            raise ValueError(f"priors (K,), means (K, D), covariances (K, D, D) disagree: {self.priors.shape}, {self.means.shape}, "
                             f"{self.covariances.shape}")
        if np.any(self.priors < 0) or not np.isclose(self.priors.sum(), 1.0):
            raise ValueError("priors must be non-negative and sum to 1")
        try:
            np.linalg.cholesky(self.covariances)
        except np.linalg.LinAlgError:
            raise ValueError("every covariance must be symmetric positive definite") from None
        self.n_iter = 0
        self.converged = True
        self.n_reseeds = 0

    @property
    def n_components(self) -> int:
        """K."""
        return self.means.shape[0]

    @property
    def n_dims(self) -> int:
        """D, including the time dimension for trajectory data."""
        return self.means.shape[1]

    @classmethod
    def fit(cls, X, n_components: int, seed: int = 0, reg: float = 1e-6, max_iter: int = 500,
            tol: float = 1e-5, n_init: int = 1, init_labels=None) -> "GMM":
        """Maximum-likelihood GMM by EM from a k-means initialisation (V-A).

        Parameters
        ----------
        X : (N, D) data (for trajectories: time in the first column)
        n_components : int, K
        seed : int, seeds the k-means initialisations
        reg : float or (D,) array, added to the diagonal of every covariance (covariance floor,
            absolute, as scikit-learn's ``reg_covar``)
        max_iter, tol : EM stops when the mean log-likelihood per point changes by less than ``tol``
        n_init : int, number of EM restarts (different k-means initialisations); the best is kept
        init_labels : (N,) ints in 0..K−1, optional: start from this hard assignment instead of k-means
        """
        X = finite_array("X", X, ndim=2)
        N = X.shape[0]
        K = _check_components(n_components, N, len(np.unique(X, axis=0)))
        reg = np.asarray(reg, dtype=float)
        if reg.shape not in ((), (X.shape[1],)) or np.any(reg < 0) or not np.all(np.isfinite(reg)):
            raise ValueError(f"reg must be a number ≥ 0 or {X.shape[1]} of them, got {reg}")
        rng = np.random.default_rng(seed)
        family = GaussianFamily(reg)
        data = family.data(X)
        best = None
        if init_labels is not None:
            init_labels = np.asarray(init_labels)
            if init_labels.shape != (N,) or init_labels.min() < 0 or init_labels.max() >= K:
                raise ValueError(f"init_labels must be {N} integers in 0..{K - 1}")
        for _ in range(1 if init_labels is not None else int(n_init)):
            labels = init_labels if init_labels is not None else kmeans(X, K, rng)
            resp0 = labels_to_responsibilities(labels, K)
            try:
                result = expectation_maximization(family, data, resp0, max_iter, tol)
            except np.linalg.LinAlgError:
                raise ValueError(f"a covariance became singular fitting K = {K} components to {N} points; increase reg (now {reg})") from None
            if best is None or result.log_likelihood > best.log_likelihood:
                best = result
        gmm = cls(**best.params)
        gmm.n_iter, gmm.converged, gmm.n_reseeds = best.n_iter, best.converged, best.n_reseeds
        return gmm

    def log_likelihood(self, X) -> float:
        """L = Σ_n log p(x_n), natural log."""
        X = finite_array("X", X, ndim=2)
        return float(logsumexp(np.log(self.priors) + gaussian_log_pdf(X, self.means, self.covariances), axis=1).sum())

    @property
    def n_parameters(self) -> int:
        """n_p = (K − 1) + K (D + D (D + 1) / 2) (V-C)."""
        K, D = self.n_components, self.n_dims
        return (K - 1) + K * (D + D * (D + 1) // 2)

    def bic(self, X) -> float:
        """S_BIC = −L + n_p / 2 · log N (V-C)."""
        X = finite_array("X", X, ndim=2)
        return -self.log_likelihood(X) + 0.5 * self.n_parameters * np.log(X.shape[0])

    def regress(self, x_in, in_dims=(0,), covariance: str = "beta2"):
        """Gaussian mixture regression (V-D, eqs. 10–11).

        β_k(x_in) ∝ π_k N(x_in; μ_in,k, Σ_in,k): the priors included, as the authors' own code does (eq. 11 leaves π_k out).

        Parameters
        ----------
        x_in : (N,) or (N, I) query points (for trajectories: times)
        in_dims : the input dimensions of the model
        covariance : "beta2" (the paper: Σ̂ = Σ β_k² Σ̂_k) or "total" (law of total variance:
            Σ β_k (Σ̂_k + ξ̂_k ξ̂_kᵀ) − ξ̂ ξ̂ᵀ)

        Returns
        -------
        mean : (N, Q), cov : (N, Q, Q) with Q = D − I
        """
        in_dims = list(in_dims)
        out = [d for d in range(self.n_dims) if d not in in_dims]
        if not in_dims or len(set(in_dims)) != len(in_dims) or any(d < 0 or d >= self.n_dims for d in in_dims):
            raise ValueError(f"in_dims must be distinct indices in 0..{self.n_dims - 1}, got {in_dims}")
        if covariance not in ("beta2", "total"):
            raise ValueError(f"covariance must be 'beta2' or 'total', got {covariance!r}")
        x_in = finite_array("x_in", x_in, ndim=(1, 2))
        if x_in.ndim == 1:
            x_in = x_in[:, None]
        if x_in.shape[1] != len(in_dims):
            raise ValueError(f"x_in must have {len(in_dims)} columns, got {x_in.shape}")
        mu_i, mu_o = self.means[:, in_dims], self.means[:, out]
        S = self.covariances
        S_ii = S[:, in_dims][:, :, in_dims]
        S_oi = S[:, out][:, :, in_dims]
        S_oo = S[:, out][:, :, out]
        gain = S_oi @ np.linalg.inv(S_ii)  # (K, Q, I)
        log_w = np.log(self.priors) + gaussian_log_pdf(x_in, mu_i, S_ii)  # (N, K)
        beta = np.exp(log_w - logsumexp(log_w, axis=1, keepdims=True))
        cond_mean = mu_o[None] + np.einsum("kqi,nki->nkq", gain, x_in[:, None, :] - mu_i[None])  # (N, K, Q)
        cond_cov = S_oo - gain @ np.transpose(S_oi, (0, 2, 1))  # (K, Q, Q), eq. 10
        mean = np.einsum("nk,nkq->nq", beta, cond_mean)
        if covariance == "beta2":
            cov = np.einsum("nk,kqr->nqr", beta ** 2, cond_cov)
        else:
            second = np.einsum("nk,nkqr->nqr", beta, cond_cov[None] + cond_mean[..., :, None] * cond_mean[..., None, :])
            cov = second - mean[:, :, None] * mean[:, None, :]
        cov = 0.5 * (cov + np.transpose(cov, (0, 2, 1)))
        return mean, cov

    def arrays(self, prefix: str = "") -> dict:
        """The parameters as named arrays (for saving)."""
        return {prefix + "priors": self.priors, prefix + "means": self.means, prefix + "covariances": self.covariances}


# ---------------------------------------------------------------------------- time-encoded BMM
class TimedBernoulliFamily:
    """The EM hooks of the time-encoded Bernoulli mixture (V-B) for :func:`expectation_maximization`.

    data = (t (N,) seconds, H (N, n_hands) in {0, 1}); each component has a Gaussian over t (variance
    floored by ``t_reg``, s²) and a Bernoulli vector p (n_hands,) clipped to [P_FLOOR, 1 − P_FLOOR].
    """

    P_FLOOR = 1e-6

    def __init__(self, t_reg: float):
        self.t_reg = t_reg

    def m_step(self, data, resp):
        t, H = data
        mass = resp.sum(0) + 10 * np.finfo(float).eps
        t_mean = resp.T @ t / mass
        t_var = (resp * (t[:, None] - t_mean) ** 2).sum(0) / mass + self.t_reg
        p = np.clip(resp.T @ H / mass[:, None], self.P_FLOOR, 1 - self.P_FLOOR)
        return {"priors": mass / mass.sum(), "t_means": t_mean, "t_vars": t_var, "p": p}

    def log_joint(self, data, params):
        t, H = data
        return (np.log(params["priors"]) + _log_normal_1d(t, params["t_means"], params["t_vars"])
                + H @ np.log(params["p"]).T + (1 - H) @ np.log1p(-params["p"]).T)


def _log_normal_1d(t, mean, var):
    return -0.5 * (LOG_2PI + np.log(var) + (t[:, None] - mean) ** 2 / var)


class TimedBMM:
    """Bernoulli mixture over hand states h, each component also carrying a Gaussian over time (V-B).

    p(t, h) = Σ_k π_k N(t; μ_k, σ²_k) Π_i p_k,i^h_i (1 − p_k,i)^(1−h_i), so that regression on t
    gives P(h = 1 | t) and the reproduced hands open and close at the demonstrated moments.

    Attributes
    ----------
    priors : (K,), t_means : (K,) seconds, t_vars : (K,) s², p : (K, Q) in (0, 1)
    """

    def __init__(self, priors, t_means, t_vars, p):
        self.priors = finite_array("priors", priors, ndim=1)
        self.t_means = finite_array("t_means", t_means, ndim=1)
        self.t_vars = finite_array("t_vars", t_vars, ndim=1)
        self.p = finite_array("p", p, ndim=2)
        K = len(self.priors)
        if self.t_means.shape != (K,) or self.t_vars.shape != (K,) or self.p.shape[0] != K:
            raise ValueError("priors, t_means, t_vars and p disagree on the number of components")
        if np.any(self.t_vars <= 0) or np.any((self.p <= 0) | (self.p >= 1)):
            raise ValueError("t_vars must be > 0 and p strictly inside (0, 1)")
        self.n_iter, self.converged, self.n_reseeds = 0, True, 0

    @property
    def n_components(self) -> int:
        """K."""
        return len(self.priors)

    @staticmethod
    def _check(t, H):
        t = finite_array("t", t, ndim=1)
        H = finite_array("H", H, ndim=2)
        if H.shape[0] != t.shape[0]:
            raise ValueError(f"t ({t.shape[0]},) and H {H.shape} must have one row per point")
        if not np.all((H == 0) | (H == 1)):
            raise ValueError("H must hold only 0 and 1")
        return t, H

    @classmethod
    def fit(cls, t, H, n_components: int, seed: int = 0, max_iter: int = 500, tol: float = 1e-5) -> "TimedBMM":
        """Fit by EM from a k-means initialisation on (standardised t, h).

        Parameters
        ----------
        t : (N,) times, seconds; H : (N, Q) binary
        """
        t, H = cls._check(t, H)
        N = len(t)
        features = np.column_stack([(t - t.mean()) / (t.std() or 1.0), H])
        K = _check_components(n_components, N, len(np.unique(features, axis=0)))
        rng = np.random.default_rng(seed)
        family = TimedBernoulliFamily(t_reg=1e-6 * (t.var() or 1.0))
        resp0 = labels_to_responsibilities(kmeans(features, K, rng), K)
        result = expectation_maximization(family, (t, H), resp0, max_iter, tol)
        bmm = cls(**result.params)
        bmm.n_iter, bmm.converged, bmm.n_reseeds = result.n_iter, result.converged, result.n_reseeds
        return bmm

    def _params(self):
        return {"priors": self.priors, "t_means": self.t_means, "t_vars": self.t_vars, "p": self.p}

    def log_likelihood(self, t, H) -> float:
        """L = Σ_n log p(t_n, h_n), natural log."""
        t, H = self._check(t, H)
        return float(logsumexp(TimedBernoulliFamily(0).log_joint((t, H), self._params()), axis=1).sum())

    @property
    def n_parameters(self) -> int:
        """n_p = (K − 1) + K (2 + Q): prior, time mean and variance, and Q Bernoulli parameters."""
        K, Q = self.p.shape
        return (K - 1) + K * (2 + Q)

    def bic(self, t, H) -> float:
        """S_BIC = −L + n_p / 2 · log N."""
        return -self.log_likelihood(t, H) + 0.5 * self.n_parameters * np.log(len(np.asarray(t)))

    def predict_proba(self, t) -> np.ndarray:
        """P(h_i = 1 | t) = Σ_k β_k(t) p_k,i with β_k ∝ π_k N(t; μ_k, σ²_k). t (N,) → (N, Q)."""
        t = finite_array("t", t, ndim=1)
        log_w = np.log(self.priors) + _log_normal_1d(t, self.t_means, self.t_vars)
        beta = np.exp(log_w - logsumexp(log_w, axis=1, keepdims=True))
        return beta @ self.p

    def arrays(self, prefix: str = "") -> dict:
        """The parameters as named arrays (for saving)."""
        return {prefix + k: v for k, v in self._params().items()}


# ---------------------------------------------------------------------------- model selection
def select_by_bic(fit, data, max_components: int = 10, **fit_kwargs):
    """Fit K = 1..max_components with ``fit(*data, K, **fit_kwargs)`` and keep the lowest BIC (V-C).

    Works for both mixture kinds: ``select_by_bic(GMM.fit, X)`` or ``select_by_bic(TimedBMM.fit, (t, H))``.
    K stops early where the data cannot support more components.

    Returns
    -------
    best : the model with the minimum S_BIC
    scores : dict K → S_BIC
    """
    data = data if isinstance(data, tuple) else (data,)
    if int(max_components) != max_components or max_components < 1:
        raise ValueError(f"max_components must be a positive integer, got {max_components}")
    scores, models = {}, {}
    n_points = len(data[0])
    for K in range(1, int(max_components) + 1):
        if K > n_points:
            break
        try:
            model = fit(*data, K, **fit_kwargs)
        except ValueError as exc:
            if "more than the data supports" in str(exc) and K > 1:
                break
            raise
        scores[K] = float(model.bic(*data))
        models[K] = model
    best = min(scores, key=scores.get)
    return models[best], scores

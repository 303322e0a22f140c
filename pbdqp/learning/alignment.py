"""Temporal alignment (paper IV-D): dynamic time warping with a Sakoe–Chiba window and slope constraint."""

from __future__ import annotations

import numpy as np

from ..util.checks import finite_array


def _window_radius(window, Ta: int, Tb: int) -> float:
    if window is None:
        return np.inf
    if isinstance(window, (bool, np.bool_)):
        raise ValueError("window must be a fraction, a number of steps, or None")
    if isinstance(window, (int, np.integer)):
        if window < 0:
            raise ValueError(f"window must be ≥ 0, got {window}")
        return float(window)
    window = float(window)
    if not 0 <= window <= 1:
        raise ValueError(f"a fractional window must be in [0, 1], got {window}")
    return window * max(Ta, Tb)


def dtw(a, b, window=0.1, slope: int = 1):
    """Dynamic time warping of two sequences (paper IV-D).

    The path runs from (0, 0) to (Ta−1, Tb−1) with steps (1, 0), (0, 1), (1, 1) (boundary,
    monotonicity, continuity); its cost is the sum of the Euclidean distances ‖a_i − b_j‖ over the
    cells it visits. Sakoe–Chiba adjustment window: every cell satisfies
    abs(i − j (Ta−1)/(Tb−1)) ≤ r. Sakoe–Chiba slope constraint P = ``slope``: between two
    non-diagonal steps there are at least P diagonal steps (P = 0: no constraint), so the local
    slope stays within [1/(P+1), P+1].

    Parameters
    ----------
    a : (Ta, D) or (Ta,) array
    b : (Tb, D) or (Tb,) array
    window : float in [0, 1] (fraction of the longer length), int (steps), or None (no window)
    slope : int ≥ 0

    Returns
    -------
    path : (L, 2) int array of (i, j) pairs
    cost : float
    """
    a = finite_array("a", a, ndim=(1, 2))
    b = finite_array("b", b, ndim=(1, 2))
    a = a[:, None] if a.ndim == 1 else a
    b = b[:, None] if b.ndim == 1 else b
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"a and b must have the same dimension, got {a.shape} and {b.shape}")
    Ta, Tb = len(a), len(b)
    if Ta < 1 or Tb < 1:
        raise ValueError("sequences must not be empty")
    if int(slope) != slope or slope < 0:
        raise ValueError(f"slope must be an integer ≥ 0, got {slope}")
    P = int(slope)
    r = _window_radius(window, Ta, Tb)
    dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))
    ii, jj = np.meshgrid(np.arange(Ta), np.arange(Tb), indexing="ij")
    ratio = (Ta - 1) / (Tb - 1) if Tb > 1 else 0.0
    allowed = np.abs(ii - jj * ratio) <= r + 1e-9
    dist = np.where(allowed, dist, np.inf)
    S = P + 1  # states: diagonal steps since the last non-diagonal step, capped at P
    g = np.full((S, Ta, Tb), np.inf)
    # back pointers: move (0 diag, 1 vertical i-1, 2 horizontal j-1) and previous state
    move = np.full((S, Ta, Tb), -1, dtype=np.int8)
    prev = np.full((S, Ta, Tb), -1, dtype=np.int16)
    if not allowed[0, 0]:
        raise ValueError("the window excludes the start of the path")
    g[P, 0, 0] = dist[0, 0]
    for s in range(1, Ta + Tb - 1):
        i = np.arange(max(0, s - Tb + 1), min(Ta, s + 1))
        j = s - i
        d = dist[i, j]
        # diagonal moves
        di = i >= 1
        dj = j >= 1
        both = di & dj
        ib, jb = i[both] - 1, j[both] - 1
        for k in range(S):
            src = [k - 1] if k >= 1 else []
            if k == P:
                src = sorted(set(src + [P]))
            if P == 0:
                src = [0]
            best = np.full(len(i), np.inf)
            bprev = np.full(len(i), -1)
            bmove = np.full(len(i), -1)
            for sk in src:
                cand = np.full(len(i), np.inf)
                cand[both] = g[sk, ib, jb]
                better = cand < best
                best[better], bprev[better], bmove[better] = cand[better], sk, 0
            if k == 0:  # non-diagonal moves leave state P (or any state when P = 0)
                sk = P
                for m, (mask, ip, jp) in enumerate(((di, i - 1, j), (dj, i, j - 1)), start=1):
                    cand = np.full(len(i), np.inf)
                    cand[mask] = g[sk, ip[mask], jp[mask]]
                    better = cand < best
                    best[better], bprev[better], bmove[better] = cand[better], sk, m
            g[k, i, j] = best + d
            move[k, i, j] = bmove
            prev[k, i, j] = bprev
    k = int(np.argmin(g[:, Ta - 1, Tb - 1]))
    cost = float(g[k, Ta - 1, Tb - 1])
    if not np.isfinite(cost):
        raise ValueError(f"no admissible warping path for lengths {Ta} and {Tb} with window {window} and slope {P}")
    path = [(Ta - 1, Tb - 1)]
    i, j = Ta - 1, Tb - 1
    while (i, j) != (0, 0):
        m, pk = move[k, i, j], prev[k, i, j]
        i, j = (i - 1, j - 1) if m == 0 else (i - 1, j) if m == 1 else (i, j - 1)
        k = int(pk)
        path.append((i, j))
    return np.array(path[::-1], dtype=int), cost


def warp_to_reference(path: np.ndarray, T_ref: int, smooth: int = 7) -> np.ndarray:
    """For each reference step j, the (fractional) demonstration index matched to it.

    The raw warp is the mean of the demonstration indices that the path pairs with j; a DTW path is
    a staircase, so the warp is then smoothed by a centred moving average of ``smooth`` steps
    (shrinking at the ends, which stay fixed), which keeps it monotone. Returns (T_ref,) floats.
    """
    sums = np.bincount(path[:, 1], weights=path[:, 0], minlength=T_ref)
    counts = np.bincount(path[:, 1], minlength=T_ref)
    raw = sums / np.maximum(counts, 1)
    if smooth <= 1 or T_ref < 3:
        return raw
    half = smooth // 2
    out = raw.copy()
    for j in range(1, T_ref - 1):
        r = min(half, j, T_ref - 1 - j)
        out[j] = raw[j - r: j + r + 1].mean()
    return out


def interpolate_rows(values: np.ndarray, s: np.ndarray) -> np.ndarray:
    """values (T, d) sampled at fractional indices s (T',) by linear interpolation."""
    lo = np.clip(np.floor(s).astype(int), 0, len(values) - 1)
    hi = np.clip(lo + 1, 0, len(values) - 1)
    w = (s - lo)[:, None]
    return (1 - w) * values[lo] + w * values[hi]


def align(demos, reference: int | None = None, window=0.1, slope: int = 1, variance: float = 0.98):
    """Align every demonstration to a reference by DTW in the joint latent space of θ, x and y.

    Each variable set is projected by its own PCA and scaled to unit total variance, so θ (radians)
    and x, y (metres) weigh alike. The warp found for a demonstration is applied to all four of its
    variables: θ, x and y by linear interpolation at the matched (fractional) times, h by the
    nearest sample, so h stays binary.

    Parameters
    ----------
    demos : DemoSet
    reference : int, optional
        Index of the reference demonstration. Default: the one closest (in the latent space) to the
        mean of all demonstrations.

    Returns
    -------
    DemoSet
        A new DemoSet with the same T; the input is not modified.
    """
    from .latent import PCA

    feats = []
    for X in demos.variables().values():
        pca = PCA.fit(X.reshape(-1, X.shape[2]), variance=variance)
        if pca.n_components == 0:
            continue
        Z = pca.project(X)
        feats.append(Z / np.sqrt(pca.eigenvalues.sum()))
    if not feats:
        return demos.replace()
    Z = np.concatenate(feats, axis=2)
    n, T = demos.n, demos.T
    if reference is None:
        mean = Z.mean(axis=0)
        reference = int(np.argmin(((Z - mean) ** 2).sum(axis=(1, 2))))
    if not 0 <= reference < n:
        raise ValueError(f"reference must index a demonstration in 0..{n - 1}, got {reference}")
    theta, x, h = [], [], []
    for k in range(n):
        if k == reference:
            s = np.arange(T, dtype=float)
        else:
            path, _ = dtw(Z[k], Z[reference], window=window, slope=slope)
            s = warp_to_reference(path, T)
        theta.append(interpolate_rows(demos.theta[k], s))
        x.append(interpolate_rows(demos.x[k], s))
        h.append(demos.h[k][np.clip(np.rint(s).astype(int), 0, T - 1)])
    meta = dict(demos.meta, aligned_to=reference)
    return demos.replace(theta=np.stack(theta), x=np.stack(x), h=np.stack(h), meta=meta)

"""DTW against brute-force enumeration of every admissible warping path (paper IV-D)."""

import itertools

import numpy as np
import pytest

from pbdqp import dtw


def admissible_paths(Ta, Tb):
    """Every path from (0, 0) to (Ta−1, Tb−1) with steps (1,0), (0,1), (1,1)."""
    def rec(path):
        i, j = path[-1]
        if (i, j) == (Ta - 1, Tb - 1):
            yield list(path)
            return
        for di, dj in ((1, 1), (1, 0), (0, 1)):
            if i + di < Ta and j + dj < Tb:
                path.append((i + di, j + dj))
                yield from rec(path)
                path.pop()
    yield from rec([(0, 0)])


def satisfies_slope(path, P):
    """Between any two non-diagonal steps there are at least P diagonal steps."""
    steps = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:])]
    last = None
    for k, s in enumerate(steps):
        if s != (1, 1):
            if last is not None and k - last - 1 < P:
                return False
            last = k
    return True


def brute_force(a, b, window, P):
    Ta, Tb = len(a), len(b)
    best, best_path = np.inf, None
    ratio = (Ta - 1) / (Tb - 1)
    for path in admissible_paths(Ta, Tb):
        if window is not None and any(abs(i - j * ratio) > window + 1e-9 for i, j in path):
            continue
        if not satisfies_slope(path, P):
            continue
        cost = sum(np.linalg.norm(a[i] - b[j]) for i, j in path)
        if cost < best - 1e-12:
            best, best_path = cost, path
    return best, best_path


@pytest.mark.parametrize("P", [0, 1, 2])
@pytest.mark.parametrize("window", [None, 2])
def test_matches_brute_force(P, window):
    rng = np.random.default_rng(P * 10 + (window or 0))
    checked = 0
    for Ta, Tb in itertools.product(range(3, 7), repeat=2):
        a = rng.normal(size=(Ta, 2))
        b = rng.normal(size=(Tb, 2))
        expected, _ = brute_force(a, b, window, P)
        if not np.isfinite(expected):
            with pytest.raises(ValueError, match="no admissible warping path"):
                dtw(a, b, window=window, slope=P)
            continue
        path, cost = dtw(a, b, window=window, slope=P)
        assert cost == pytest.approx(expected, rel=1e-12, abs=1e-12)
        # the returned path is itself admissible and has the returned cost
        assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (Ta - 1, Tb - 1)
        steps = np.diff(path, axis=0)
        assert np.all((steps >= 0) & (steps <= 1)) and np.all(steps.sum(1) >= 1)
        assert satisfies_slope([tuple(p) for p in path], P)
        assert sum(np.linalg.norm(a[i] - b[j]) for i, j in path) == pytest.approx(cost, rel=1e-12)
        checked += 1
    assert checked > 5


def test_window_is_respected():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(40, 3)), rng.normal(size=(40, 3))
    for r in (1, 3, 6):
        path, _ = dtw(a, b, window=r, slope=0)
        assert np.all(np.abs(path[:, 0] - path[:, 1]) <= r)
    path, _ = dtw(a, b, window=0.1, slope=1)
    assert np.all(np.abs(path[:, 0] - path[:, 1]) <= 4)


def test_identical_signals_give_diagonal_and_zero_cost():
    a = np.sin(np.linspace(0, 4, 50))[:, None]
    path, cost = dtw(a, a)
    assert cost == 0.0
    np.testing.assert_array_equal(path, np.column_stack([np.arange(50), np.arange(50)]))


def test_time_warped_copy_is_aligned_back():
    from pbdqp.learning.alignment import interpolate_rows, warp_to_reference

    T = 100
    s = np.linspace(0, 1, T)
    ref = np.column_stack([np.sin(2 * np.pi * s), np.cos(3 * np.pi * s)])
    warped_time = s + 0.08 * np.sin(2 * np.pi * s)  # a smooth, monotone, non-linear warp
    warped = np.column_stack([np.sin(2 * np.pi * warped_time), np.cos(3 * np.pi * warped_time)])
    before = np.linalg.norm(warped - ref)
    path, _ = dtw(warped, ref, window=0.15, slope=1)
    aligned = interpolate_rows(warped, warp_to_reference(path, T))
    after = np.linalg.norm(aligned - ref)
    assert after < 0.05 * before


def test_bad_input():
    with pytest.raises(ValueError, match="same dimension"):
        dtw(np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        dtw(np.array([0.0, np.nan, 1.0]), np.zeros(3))
    with pytest.raises(ValueError, match="slope"):
        dtw(np.zeros(5), np.zeros(5), slope=-1)
    with pytest.raises(ValueError, match="no admissible"):
        dtw(np.zeros(3), np.zeros(12), window=None, slope=1)  # slope 1 allows at most a 2:1 ratio

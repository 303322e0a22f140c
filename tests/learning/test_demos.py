"""Demonstrations, PCA and the learned skill (paper IV-A, IV-B, Table II)."""

import numpy as np
import pytest

from pbdqp import DemoSet
from pbdqp.scenes import load


@pytest.fixture(scope="module")
def chess():
    return load("chess").demos


def test_from_recordings_resamples_and_computes_forward_kinematics(hoap2, rng):
    recs, objects = [], []
    for k, L in enumerate((1200, 2500, 1800)):
        t = np.concatenate([[0.0], np.sort(rng.uniform(0.01, 1.99 + k, L - 2)), [2.0 + k]])
        theta = hoap2.rest + 0.2 * np.sin(np.outer(t, np.arange(1, 10)) * 0.5)
        h = np.column_stack([(t > t[-1] / 2), np.zeros(L)]).astype(float)
        recs.append((t, theta, h))
        objects.append([0.1, -0.05, -0.05])
    demos = DemoSet.from_recordings(recs, np.array(objects), hoap2, T=50)
    assert demos.theta.shape == (3, 50, 9) and demos.x.shape == (3, 50, 6) and demos.h.shape == (3, 50, 2)
    np.testing.assert_allclose(demos.t[[0, -1]], [0.0, 3.0])
    np.testing.assert_allclose(demos.x, hoap2.hands(demos.theta.reshape(-1, 9)).reshape(3, 50, 6), atol=1e-14)
    np.testing.assert_allclose(demos.theta[:, 0], np.array([r[1][0] for r in recs]), atol=1e-12)
    np.testing.assert_allclose(demos.theta[:, -1], np.array([r[1][-1] for r in recs]), atol=1e-12)
    assert set(np.unique(demos.h)) <= {0.0, 1.0}
    assert np.all(demos.h[:, :20, 0] == 0) and np.all(demos.h[:, -20:, 0] == 1)
    np.testing.assert_allclose(demos.y, demos.x - demos.objects[:, None, :])
    np.testing.assert_allclose(demos.objects, np.tile([0.1, -0.05, -0.05], (3, 2)))


def test_demoset_save_load_roundtrip(chess, tmp_path):
    path = chess.save(tmp_path / "d.npz")
    back = DemoSet.load(path)
    for k in ("t", "theta", "x", "h", "objects"):
        np.testing.assert_array_equal(getattr(back, k), getattr(chess, k))
    assert back.meta == chess.meta


def test_repr_is_a_short_summary(chess):
    text = repr(chess)
    assert len(text) < 2000 and text.startswith("DemoSet(n=7, T=100, joints=9, hands=2")

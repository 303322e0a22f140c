"""Demonstrations, PCA and the learned skill (paper IV-A, IV-B, Table II)."""

import numpy as np

from pbdqp import PCA


def test_pca_matches_eigendecomposition(rng):
    Z = rng.normal(size=(500, 3)) * [3.0, 1.0, 0.1]
    R = np.linalg.qr(rng.normal(size=(5, 5)))[0][:, :3]
    X = Z @ R.T + rng.normal(size=5)
    pca = PCA.fit(X, variance=0.98)
    w = np.sort(np.linalg.eigvalsh(np.cov(X.T)))[::-1]
    np.testing.assert_allclose(pca.eigenvalues, np.clip(w, 0, None), atol=1e-10)
    expected_D = int(np.argmax(np.cumsum(w) / w.sum() >= 0.98)) + 1
    assert pca.n_components == expected_D == 2
    np.testing.assert_allclose(pca.A.T @ pca.A, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(pca.explained[-1], 1.0)
    # projection and reconstruction are each other's inverse on the subspace
    Zp = pca.project(X)
    np.testing.assert_allclose(pca.project(pca.reconstruct(Zp)), Zp, atol=1e-10)
    full = PCA.fit(X, variance=1.0)
    np.testing.assert_allclose(full.reconstruct(full.project(X)), X, atol=1e-9)


def test_pca_of_constant_data_has_no_components():
    pca = PCA.fit(np.full((50, 4), 2.5))
    assert pca.n_components == 0 and pca.A.shape == (4, 0)
    assert pca.project(np.ones((3, 4))).shape == (3, 0)
    np.testing.assert_allclose(pca.reconstruct(np.zeros((3, 0))), np.full((3, 4), 2.5))

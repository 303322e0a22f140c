"""GMM/BMM against scikit-learn (oracle), closed forms and hand-worked formulas (paper V).

scikit-learn and scipy.stats are imported by the tests that use them: every test process collects
every module, and the two imports took 0.9 s of each one's collection (the tests run in one).
"""

import numpy as np
import pytest

from pbdqp import GMM, PCA, TimedBMM, TrajectoryModel, select_by_bic
from pbdqp.scenes import load


@pytest.fixture(scope="module")
def trajectory_data():
    """Time-augmented latent data of the chess demonstrations' joint angles: [t, ξ^θ] (700, 1 + D)."""
    demos = load("chess").demos
    X = demos.theta.reshape(-1, demos.theta.shape[2])
    pca = PCA.fit(X)
    xi = pca.project(demos.theta).reshape(-1, pca.n_components)
    return np.column_stack([np.tile(demos.t, demos.n), xi])


def sample_mixture(rng, K, N):
    means = np.array([[6.0 * np.cos(2 * np.pi * k / K), 6.0 * np.sin(2 * np.pi * k / K)] for k in range(K)])
    labels = rng.integers(K, size=N)
    A = rng.normal(size=(K, 2, 2)) * 0.5
    X = means[labels] + np.einsum("nij,nj->ni", A[labels], rng.normal(size=(N, 2)))
    return X


@pytest.mark.parametrize("K", range(1, 11))
def test_em_reaches_sklearn_likelihood_from_the_same_start(trajectory_data, K):
    """Same data, same k-means start, same regularisation: our EM ends at least as high as sklearn's."""
    from sklearn.mixture import GaussianMixture
    from pbdqp.learning.mixture import GaussianFamily, labels_to_responsibilities, kmeans

    X = trajectory_data
    labels = kmeans(X, K, np.random.default_rng(K))
    start = GaussianFamily(1e-6).m_step(GaussianFamily.data(X), labels_to_responsibilities(labels, K))
    sk = GaussianMixture(K, covariance_type="full", reg_covar=1e-6, max_iter=1000, tol=1e-6,
                         weights_init=start["priors"], means_init=start["means"],
                         precisions_init=np.linalg.inv(start["covariances"])).fit(X)
    L_sk = sk.score(X) * len(X)
    ours = GMM.fit(X, K, seed=0, reg=1e-6, init_labels=labels, tol=1e-10, max_iter=5000)
    L = ours.log_likelihood(X)
    assert L >= L_sk - 1e-6 * abs(L_sk)
    # our log-likelihood formula agrees with scikit-learn's on the same parameters
    sk_same = GaussianMixture(K, covariance_type="full")
    sk_same.weights_, sk_same.means_, sk_same.covariances_ = ours.priors, ours.means, ours.covariances
    sk_same.precisions_cholesky_ = np.linalg.cholesky(np.linalg.inv(ours.covariances))
    assert sk_same.score(X) * len(X) == pytest.approx(L, rel=1e-10)


def test_kmeans_initialised_fit_is_competitive_with_sklearn(trajectory_data):
    """From its own k-means starts (best of 5 restarts each), GMM.fit is within 5 % of sklearn's
    log-likelihood for every K: EM on this data has several local optima, and which one a start
    reaches is luck, so this checks the initialisation is not systematically worse."""
    from sklearn.mixture import GaussianMixture
    X = trajectory_data
    for K in (2, 4, 6, 8):
        L = GMM.fit(X, K, n_init=5).log_likelihood(X)
        L_sk = GaussianMixture(K, covariance_type="full", reg_covar=1e-6, n_init=5, random_state=0).fit(X).score(X) * len(X)
        assert L >= L_sk - 0.05 * abs(L_sk)


def test_bic_formula_by_hand(trajectory_data):
    from scipy.stats import multivariate_normal
    X = trajectory_data
    g = GMM.fit(X, 3)
    N, D = X.shape
    L = sum(np.log(sum(g.priors[k] * multivariate_normal(g.means[k], g.covariances[k]).pdf(x) for k in range(3))) for x in X)
    n_p = (3 - 1) + 3 * (D + D * (D + 1) / 2)
    assert g.n_parameters == n_p
    assert g.bic(X) == pytest.approx(-L + n_p / 2 * np.log(N), rel=1e-10)


def test_em_increases_likelihood_monotonically(trajectory_data):
    from pbdqp.learning.mixture import GaussianFamily, labels_to_responsibilities, expectation_maximization, kmeans

    X = trajectory_data
    resp0 = labels_to_responsibilities(kmeans(X, 5, np.random.default_rng(0)), 5)
    result = expectation_maximization(GaussianFamily(1e-6), GaussianFamily.data(X), resp0, max_iter=200, tol=0)
    assert np.all(np.diff(result.history) >= -1e-8 * np.abs(result.history[1:]))


@pytest.mark.parametrize("K_true", [3, 5])
def test_bic_selects_true_K(K_true):
    X = sample_mixture(np.random.default_rng(K_true), K_true, 2500)
    best, scores = select_by_bic(GMM.fit, X, max_components=8)
    assert best.n_components == K_true
    assert min(scores, key=scores.get) == K_true and len(scores) == 8


def test_gmr_single_component_is_gaussian_conditional(rng):
    A = rng.normal(size=(4, 4))
    cov = A @ A.T + 0.5 * np.eye(4)
    mean = rng.normal(size=4)
    g = GMM([1.0], mean[None], cov[None])
    t = rng.normal(size=7)
    m, C = g.regress(t, in_dims=(0,))
    expected_m = mean[1:] + np.outer(t - mean[0], cov[1:, 0] / cov[0, 0])
    expected_C = cov[1:, 1:] - np.outer(cov[1:, 0], cov[0, 1:]) / cov[0, 0]
    np.testing.assert_allclose(m, expected_m, atol=1e-12)
    np.testing.assert_allclose(C, np.broadcast_to(expected_C, C.shape), atol=1e-12)


@pytest.mark.parametrize("rule", ["beta2", "total"])
def test_gmr_matches_per_component_computation(trajectory_data, rule):
    from scipy.stats import norm
    g = GMM.fit(trajectory_data, 5)
    t = np.linspace(trajectory_data[:, 0].min() - 0.2, trajectory_data[:, 0].max() + 0.2, 40)
    m, C = g.regress(t, covariance=rule)
    for n, tn in enumerate(t):
        w = np.array([g.priors[k] * norm(g.means[k, 0], np.sqrt(g.covariances[k, 0, 0])).pdf(tn) for k in range(5)])
        beta = w / w.sum()
        means, covs = [], []
        for k in range(5):
            S = g.covariances[k]
            means.append(g.means[k, 1:] + S[1:, 0] / S[0, 0] * (tn - g.means[k, 0]))
            covs.append(S[1:, 1:] - np.outer(S[1:, 0], S[0, 1:]) / S[0, 0])
        mean = sum(b * mu for b, mu in zip(beta, means))
        if rule == "beta2":
            cov = sum(b ** 2 * c for b, c in zip(beta, covs))
        else:
            cov = sum(b * (c + np.outer(mu - mean, mu - mean)) for b, mu, c in zip(beta, means, covs))
        np.testing.assert_allclose(m[n], mean, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(C[n], cov, rtol=1e-8, atol=1e-14)
        assert np.all(np.linalg.eigvalsh(C[n]) > 0)
        np.testing.assert_array_equal(C[n], C[n].T)


def test_learned_covariance_smallest_at_via_point(rng):
    n, T = 6, 100
    t = np.linspace(0, 1, T)
    via = np.array([0.3, -0.2])
    X = np.empty((n, T, 2))
    for i in range(n):
        start, end = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
        w = np.clip(1 - np.abs(t - 0.5) / 0.5, 0, 1)[:, None] ** 2  # 1 at the via-point, 0 at the ends
        line = start + (end - start) * t[:, None]
        X[i] = (1 - w) * line + w * via + 0.002 * rng.normal(size=(T, 2))
    model = TrajectoryModel.fit(t, X)
    # The moment-matching covariance shows the via-point; the paper's β² rule does not reliably when
    # BIC picks many components that each follow one demonstration (see README, "Decisions").
    ref = model.reference(covariance="total")  # (the default)
    size = np.trace(ref.cov, axis1=1, axis2=2)
    assert abs(t[np.argmin(size)] - 0.5) <= 0.05
    assert size[50] < 0.15 * size[[5, 95]].min()
    np.testing.assert_allclose(ref.mean[50], via, atol=0.06)  # GMR smooths the kink of each path


def test_bmm_regression_gives_hand_state_over_time(rng):
    t = np.tile(np.linspace(0, 1, 100), 5)
    closed = (t > 0.4) & (t < 0.7)
    H = np.column_stack([closed, np.zeros_like(closed)]).astype(float)
    best, scores = select_by_bic(TimedBMM.fit, (t, H), max_components=6)
    p = best.predict_proba(np.array([0.1, 0.55, 0.9]))
    assert p[0, 0] < 0.1 and p[1, 0] > 0.9 and p[2, 0] < 0.1
    assert np.all(p[:, 1] < 1e-3)
    K, Q = best.p.shape
    assert best.n_parameters == (K - 1) + K * (2 + Q)
    L = best.log_likelihood(t, H)
    assert best.bic(t, H) == pytest.approx(-L + best.n_parameters / 2 * np.log(len(t)))


def test_bmm_log_likelihood_by_hand():
    from scipy.stats import norm
    bmm = TimedBMM([0.4, 0.6], [0.2, 0.8], [0.01, 0.02], [[0.9, 0.2], [0.1, 0.7]])
    t = np.array([0.1, 0.5, 0.9])
    H = np.array([[1, 0], [0, 1], [1, 1]], float)
    L = 0.0
    for tn, h in zip(t, H):
        p = 0.0
        for k in range(2):
            bern = np.prod(bmm.p[k] ** h * (1 - bmm.p[k]) ** (1 - h))
            p += bmm.priors[k] * norm(bmm.t_means[k], np.sqrt(bmm.t_vars[k])).pdf(tn) * bern
        L += np.log(p)
    assert bmm.log_likelihood(t, H) == pytest.approx(L, rel=1e-12)


def test_bad_input_names_the_problem():
    X = np.random.default_rng(0).normal(size=(20, 2))
    with pytest.raises(ValueError, match="more than the data supports"):
        GMM.fit(X[:3], 5)
    with pytest.raises(ValueError, match="NaN"):
        GMM.fit(np.vstack([X, [np.nan, 0]]), 2)
    with pytest.raises(ValueError, match="dimensions"):
        GMM.fit(X[:, 0], 2)
    with pytest.raises(ValueError, match="only 0 and 1"):
        TimedBMM.fit(np.arange(5.0), np.array([[0], [1], [2], [0], [1]], float), 1)
    with pytest.raises(ValueError, match="positive integer"):
        GMM.fit(X, 0)

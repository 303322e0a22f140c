"""Reliability: bad demonstrations, degenerate statistics, stressed controller, damaged files."""

import warnings

import numpy as np
import pytest

from pbdqp import DemoSet, learn, precision
from pbdqp.control.metric import MAX_PRECISION
from learned import learned

# ---------------------------------------------------------------- property-based: learn on random data


def demo_sets():
    """Random, often broken, demonstration sets of small size (a hypothesis strategy)."""
    from hypothesis import strategies as st

    @st.composite
    def draw_set(draw):
        """Random, often broken, demonstration sets of small size."""
        n = draw(st.integers(1, 4))
        T = draw(st.integers(1, 12))
        d_theta = draw(st.integers(1, 4))
        n_hands = draw(st.integers(1, 2))
        seed = draw(st.integers(0, 2 ** 16))
        rng = np.random.default_rng(seed)
        scale = draw(st.sampled_from([1e-3, 1.0, 1e3]))  # mm vs m vs km
        t = np.linspace(0, draw(st.floats(0.1, 5.0)), T)
        theta = np.cumsum(rng.normal(size=(n, T, d_theta)), axis=1) * 0.1
        x = np.cumsum(rng.normal(size=(n, T, 3 * n_hands)), axis=1) * 0.01 * scale
        h = (rng.random((n, T, n_hands)) > 0.5).astype(float)
        objects = rng.normal(size=(n, 3 * n_hands)) * scale
        defect = draw(st.sampled_from(["none", "nan", "inf", "constant_theta", "constant_x", "duplicate", "h_never_changes",
                                       "rank_deficient", "h_outside", "ragged"]))
        if defect == "nan":
            theta[rng.integers(n), rng.integers(T), 0] = np.nan
        elif defect == "inf":
            x[0, 0, 0] = np.inf
        elif defect == "constant_theta":
            theta[:] = 0.3
        elif defect == "constant_x":
            x[:] = x[0, 0]
        elif defect == "duplicate" and n >= 2:
            theta[1], x[1], h[1], objects[1] = theta[0], x[0], h[0], objects[0]
        elif defect == "h_never_changes":
            h[:] = 1.0
        elif defect == "rank_deficient":
            theta[:, :, :] = theta[:, :, :1]
        elif defect == "h_outside":
            h[0, 0, 0] = 0.5
        elif defect == "ragged":
            x = x[:, :-1] if T > 1 else x[:, :, :2]
        return t, theta, x, h, objects, defect

    return draw_set()


@pytest.fixture(scope="module")
def chess():
    return learned("chess")


def test_learn_succeeds_or_names_the_problem():
    """Random, often broken, demonstration sets (200, derandomized): learn returns a skill or names
    the defect, modifies nothing it was given, warns nothing. hypothesis is imported here, not at
    collection: every test process collects every module, and its import took ~0.5 s of each."""
    from hypothesis import HealthCheck, given, settings

    @settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True, database=None)
    @given(demo_sets())
    def check(data):
        t, theta, x, h, objects, defect = data
        originals = [a.copy() for a in data[:5]]
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no warning storms
            try:
                demos = DemoSet(t=t, theta=theta, x=x, h=h, objects=objects)
                skill = learn(demos, max_components=3)
            except ValueError as exc:
                message = str(exc)
                n, T = theta.shape[:2]
                allowed = []  # each defect has its own message; too little data may be named first
                if n == 1:
                    allowed.append("at least 2 demonstrations are needed")
                if T == 1:
                    allowed.append("at least 2 time steps")
                allowed += {"nan": ["theta contains 1 NaN or infinite value"], "inf": ["x contains 1 NaN or infinite value"],
                            "ragged": ["x must have shape"], "h_outside": ["h must hold only 0 (open) and 1 (closed)"]}.get(defect, [])
                assert any(a in message for a in allowed), (defect, (n, T), message)
                return
            finally:
                for a, b in zip(originals, data[:5]):  # nothing the user gave is modified
                    np.testing.assert_array_equal(a, b)
        for name in ("theta", "x", "y"):
            ref = skill.reference(name)
            assert np.all(np.isfinite(ref.mean)) and np.all(np.isfinite(ref.cov))
            if ref.latent_cov.shape[1]:
                assert np.all(np.linalg.eigvalsh(ref.latent_cov) > 0)
        assert np.all(np.isfinite(skill.hands())) and np.all((skill.hands() >= 0) & (skill.hands() <= 1))

    check()


def test_collapsing_component_is_reseeded(rng):
    """A component that holds no point (mass 0: it has collapsed) is re-seeded, and EM ends with
    every component holding points and an SPD covariance."""
    from pbdqp.learning.mixture import MIN_MASS, GaussianFamily, expectation_maximization

    X = np.vstack([rng.normal(size=(100, 2)), rng.normal(size=(100, 2)) + [6.0, 0.0], [[3.0, 8.0]]])
    resp0 = np.zeros((len(X), 3))
    resp0[:100, 0] = 1.0
    resp0[100:, 1] = 1.0  # component 2 starts empty
    result = expectation_maximization(GaussianFamily(1e-6), GaussianFamily.data(X), resp0, max_iter=200, tol=1e-10)
    assert result.n_reseeds >= 1
    assert np.all(result.params["priors"] * len(X) >= MIN_MASS)
    assert np.all(np.linalg.eigvalsh(result.params["covariances"]) > 0)


def test_gmr_outside_the_demonstrated_times(rng):
    skill = learned("chess")[1]
    t = np.array([-10.0, -1.0, skill.t[-1] + 1.0, skill.t[-1] + 100.0])
    for name in ("theta", "x", "y"):
        ref = skill.models[name].reference(t)
        assert np.all(np.isfinite(ref.latent_mean)) and np.all(np.linalg.eigvalsh(ref.latent_cov) > 0)
    assert np.all(np.isfinite(skill.hands(t)))


def test_precision_is_bounded():
    cov = np.diag([1.0, 1e-14, 0.0])
    W = precision(cov)
    assert np.all(np.isfinite(W))
    assert np.linalg.eigvalsh(W).max() <= MAX_PRECISION * (1 + 1e-12)
    np.testing.assert_allclose(W[0, 0], 1.0)

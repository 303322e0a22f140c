"""Demonstrations, PCA and the learned skill (paper IV-A, IV-B, Table II)."""

import numpy as np
import pytest

from pbdqp import PCA, DemoSet, Skill, align, learn
from pbdqp.scenes import load


@pytest.fixture(scope="module")
def chess():
    return load("chess").demos


@pytest.fixture(scope="module")
def chess_skill(chess):
    return learn(chess)


def test_align_keeps_input_and_shapes(chess):
    before = chess.theta.copy()
    aligned = align(chess)
    np.testing.assert_array_equal(chess.theta, before)
    assert aligned.theta.shape == chess.theta.shape and aligned is not chess
    assert set(np.unique(aligned.h)) <= {0.0, 1.0}
    # every demonstration is closer to the reference after alignment, pointwise, in the space the
    # alignment works in (each variable set's PCA scores scaled to unit total variance)
    ref = aligned.meta["aligned_to"]
    np.testing.assert_array_equal(aligned.x[ref], chess.x[ref])

    def features(d):
        out = []
        for X, X0 in ((d.theta, chess.theta), (d.x, chess.x), (d.y, chess.y)):
            pca = PCA.fit(X0.reshape(-1, X0.shape[2]))
            out.append(pca.project(X) / np.sqrt(pca.eigenvalues.sum()))
        return np.concatenate(out, axis=2)

    F0, F1 = features(chess), features(aligned)
    improved = 0
    for k in range(chess.n):
        if k != ref:
            before = np.linalg.norm(F0[k] - F0[ref], axis=1).mean()
            after = np.linalg.norm(F1[k] - F1[ref], axis=1).mean()
            assert after <= before + 1e-12  # the identity warp is always admissible
            improved += after < before - 1e-9
    assert improved >= (chess.n - 1) // 2


def test_skill_table_and_roundtrip(chess_skill, tmp_path):
    rows = chess_skill.table()
    assert [r[0] for r in rows] == ["theta", "x", "y", "h"]
    assert [r[1:4] for r in rows] == [(7, 100, 9), (7, 100, 6), (7, 100, 6), (7, 100, 2)]
    for name, n, T, d, D, K in rows[:3]:
        assert 1 <= D <= d
        assert sorted(chess_skill.models[name].bic_scores) == list(range(1, 11))  # BIC searched K = 1..10
        pca = chess_skill.models[name].pca
        floor = chess_skill.settings["angle" if name == "theta" else "length"]

        def enough(k):  # k components cover 98 % and drop at most the floor (RMS, by hand from the eigenvalues)
            return pca.explained[k - 1] >= 0.98 and np.sqrt(pca.eigenvalues[k:].sum()) <= floor

        assert enough(D) and (D == 1 or not enough(D - 1)), (name, D)
        assert K == min(chess_skill.models[name].bic_scores, key=chess_skill.models[name].bic_scores.get)
    path = chess_skill.save(tmp_path / "skill.npz")
    back = Skill.load(path)
    assert back.table() == rows
    for name in ("theta", "x", "y"):
        a, b = chess_skill.reference(name), back.reference(name)
        np.testing.assert_array_equal(a.latent_mean, b.latent_mean)
        np.testing.assert_array_equal(a.latent_cov, b.latent_cov)
    np.testing.assert_array_equal(chess_skill.hands(), back.hands())
    with np.load(path, allow_pickle=False) as f:  # plain arrays, no pickle needed
        assert "__meta__" in f.files


def test_hand_regression_closes_at_the_grasp(chess_skill):
    p = chess_skill.hands()
    closing = np.array([np.argmax(h[:, 0]) for h in chess_skill.demos.h])
    assert p[closing.min() - 5, 0] < 0.5 < p[int(np.median(closing)) + 2, 0]
    assert np.all(p[:, 1] < 0.5)  # the left hand never closes in the chess task


def test_learned_covariances_are_spd(chess_skill):
    for name in ("theta", "x", "y"):
        cov = chess_skill.reference(name).latent_cov
        assert np.all(np.linalg.eigvalsh(cov) > 0)
        np.testing.assert_allclose(cov, np.swapaxes(cov, 1, 2))


def test_constant_variable_gets_no_latent_dimension(chess):
    theta = chess.theta.copy()
    theta[:] = theta[0, 0]  # the robot never moved
    x = np.broadcast_to(chess.x[0, 0], chess.x.shape)
    demos = chess.replace(theta=theta, x=x)
    skill = learn(demos, align=False)
    assert skill.theta.n_latent == 0 and skill.theta.n_components == 0
    assert skill.reference("theta").latent_mean.shape == (100, 0)
    np.testing.assert_allclose(skill.reference("theta").mean, np.broadcast_to(chess.theta[0, 0], (100, 9)))


@pytest.mark.parametrize("change, words", [
    (dict(theta=lambda d: np.where(np.arange(9) == 3, np.nan, d.theta)), "NaN"),
    (dict(theta=lambda d: d.theta[:1], x=lambda d: d.x[:1], h=lambda d: d.h[:1], objects=lambda d: d.objects[:1]), "at least 2 demonstrations"),
    (dict(h=lambda d: d.h * 2), "only 0 .open. and 1"),
    (dict(x=lambda d: d.x[:, :, :4]), "x must have shape"),
    (dict(t=lambda d: d.t[::-1]), "increasing"),
    (dict(objects=lambda d: d.objects[:, :3]), "objects must have shape"),
])
def test_bad_demonstrations(chess, change, words):
    fields = {k: f(chess) for k, f in change.items()}
    with pytest.raises(ValueError, match=words):
        chess.replace(**fields)


def test_one_time_step_rejected(chess):
    with pytest.raises(ValueError, match="at least 2 time steps"):
        chess.replace(t=chess.t[:1], theta=chess.theta[:, :1], x=chess.x[:, :1], h=chess.h[:, :1])


def test_learn_rejects_non_demoset():
    with pytest.raises(ValueError, match="DemoSet"):
        learn(np.zeros((3, 10, 9)))


def test_skill_with_a_constant_variable_roundtrips(chess, tmp_path):
    theta = np.broadcast_to(chess.theta[0, 0], chess.theta.shape)
    demos = chess.replace(theta=theta, meta={"seed": np.int64(3), "note": "robot never moved"})
    skill = learn(demos, align=False)
    back = Skill.load(skill.save(tmp_path / "s.npz"))
    assert back.theta.gmm is None and back.table() == skill.table()
    np.testing.assert_array_equal(back.reference("x").latent_cov, skill.reference("x").latent_cov)
    assert DemoSet.load(demos.save(tmp_path / "d.npz")).meta == {"seed": 3, "note": "robot never moved"}
    with pytest.raises(ValueError, match="JSON-serialisable"):
        chess.replace(meta={"bad": object()}).save(tmp_path / "bad.npz")

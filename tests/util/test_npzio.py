"""Reliability: bad demonstrations, degenerate statistics, stressed controller, damaged files."""

import os
import pickle
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pbdqp import GMM, DemoSet, Skill, learn, precision, reproduce
from pbdqp.control.metric import MAX_PRECISION
from pbdqp.qp import JointLimits, LinearInequality
from pbdqp.scenes import grasp_points, load

# ---------------------------------------------------------------- property-based: learn on random data


@st.composite
def demo_sets(draw):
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
    return t, theta, x, h, objects


@pytest.fixture(scope="module")
def chess():
    task = load("chess")
    return task, learn(task.demos)


class Boom:
    def __reduce__(self):
        return (os.system, ("echo pwned > pwned.txt",))


def test_roundtrips_are_bit_for_bit(chess, tmp_path):
    task, skill = chess
    skill.save(tmp_path / "s.npz")
    again = Skill.load(tmp_path / "s.npz")
    again.save(tmp_path / "s2.npz")
    a, b = np.load(tmp_path / "s.npz"), np.load(tmp_path / "s2.npz")
    assert a.files == b.files
    for k in a.files:
        assert a[k].tobytes() == b[k].tobytes() and a[k].dtype == b[k].dtype
    demos = task.demos
    demos.save(tmp_path / "d.npz")
    back = DemoSet.load(tmp_path / "d.npz")
    for k in ("t", "theta", "x", "h", "objects"):
        assert getattr(back, k).tobytes() == getattr(demos, k).tobytes()


def test_damaged_files_give_clear_errors(chess, tmp_path):
    task, skill = chess
    path = skill.save(tmp_path / "s.npz")
    data = path.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated or corrupted"):
        Skill.load(tmp_path / "trunc.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="no zip header"):
        Skill.load(tmp_path / "junk.npz")
    with pytest.raises(FileNotFoundError):
        Skill.load(tmp_path / "missing.npz")
    with pytest.raises(ValueError, match="holds a 'DemoSet', not a 'Skill'"):
        Skill.load(task.demos.save(tmp_path / "d.npz"))


def test_newer_format_version_is_refused(chess, tmp_path):
    import json

    task, skill = chess
    path = skill.save(tmp_path / "s.npz")
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["__meta__"]))
    meta["version"] = 99
    arrays["__meta__"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "new.npz", **arrays)
    with pytest.raises(ValueError, match="format version 99"):
        Skill.load(tmp_path / "new.npz")


def test_pickled_objects_are_never_loaded(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    np.savez(tmp_path / "evil.npz", t=np.arange(3.0), theta=np.array([Boom()], dtype=object),
             __meta__=np.array('{"kind": "DemoSet", "version": 1}'))
    with pytest.raises(ValueError, match="pickle"):
        DemoSet.load(tmp_path / "evil.npz")
    assert not (tmp_path / "pwned.txt").exists()
    (tmp_path / "raw.pkl").write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(ValueError):
        DemoSet.load(tmp_path / "raw.pkl")


def test_interrupted_save_keeps_the_previous_file(chess, tmp_path, monkeypatch):
    task, skill = chess
    path = skill.save(tmp_path / "s.npz")
    before = path.read_bytes()

    def broken_savez(fh, **arrays):
        fh.write(b"half a file")
        raise KeyboardInterrupt("power cut")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(KeyboardInterrupt):
        skill.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["s.npz"]  # no temporary file left behind

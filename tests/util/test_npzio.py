"""Reliability: bad demonstrations, degenerate statistics, stressed controller, damaged files."""

import os
import pickle

import numpy as np
import pytest

from pbdqp import DemoSet, Skill
from learned import learned

# ---------------------------------------------------------------- property-based: learn on random data


@pytest.fixture(scope="module")
def chess():
    return learned("chess")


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

"""Skills learned once per test process, shared by every test that reads them.

Learning is deterministic (``learn(..., seed=0)``), and the tests only read a skill (what they
cache on it, its targets and weights, is what every reproduction caches on it in a user's process
too), so one learning per set of demonstrations serves them all: :func:`learned` for the shipped
tasks, :func:`learn_once` for a test's own demonstrations (the folds of written recordings, a
taught variant of a scene), and :func:`learning_shared` for code that calls :func:`pbdqp.learn`
itself — the command line run in the test's process (tests/commands.py), the examples, README's
tour. (``pbdqp.evaluate``'s own learning, and every test of :mod:`pbdqp.learning`, stay the real
``learn``: tests/evaluation compares the evaluation with folds learned here.) Without it, the
same demonstrations were learned up to nine times in one test process (measured on 2026-12-24:
60 s of the suite's 118 s of learning, its two workers summed).

What each shared learning stands for is tested where it is learned first and in the tests of
:mod:`pbdqp.learning`, which call the real ``learn`` every time.

Across the test processes and across runs, the skills are kept on disk too (:func:`keep_on_disk`,
called by tests/conftest.py with a folder of pytest's cache): the first process to need one learns
it and saves it (:meth:`pbdqp.Skill.save`, the plain ``.npz`` a user saves), the others — the other
test workers, the next run — load it. The folder is named by a digest of pbdqp's own source files
and of the versions of Python, numpy and scipy (:func:`source_fingerprint`): any change of the code
learns every skill again, as numba's cache compiles a kernel again when its file changes. Without
pytest's cache (``-p no:cacheprovider``) each process learns its own.
"""

import contextlib
import fcntl
from functools import cache
import hashlib
import json
from pathlib import Path
import platform
import shutil

import numpy as np
import scipy

import pbdqp
from pbdqp.scenes import load

_real_learn = pbdqp.learn
_SKILLS: dict = {}
_DISK: list = []  # the folder of this source's skills, when kept on disk


def source_fingerprint() -> str:
    """A digest of every Python file of the pbdqp package (its path and bytes) and of the versions of
    Python, numpy and scipy: what a learned skill depends on besides its demonstrations."""
    digest = hashlib.blake2b(digest_size=12)
    root = Path(pbdqp.__file__).parent
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    digest.update(f"{platform.python_version()} {np.__version__} {scipy.__version__}".encode())
    return digest.hexdigest()


def keep_on_disk(folder: Path, prune: bool) -> None:
    """Keep the learned skills in ``folder``/<source fingerprint>/ (and read them from there); with
    ``prune``, remove the folders of other fingerprints (skills of former code)."""
    fingerprint = source_fingerprint()
    if prune:
        for old in folder.iterdir():
            if old.is_dir() and old.name != fingerprint:
                shutil.rmtree(old, ignore_errors=True)
    (folder / fingerprint).mkdir(parents=True, exist_ok=True)
    _DISK[:] = [folder / fingerprint]


def _learned_or_loaded(key: str, demos, args, kwargs):
    """The skill of ``key``: loaded from the disk folder when a process saved it there, else learned
    (and saved), under a file lock, so that two processes do not learn the same skill at once."""
    if not _DISK:
        return _real_learn(demos, *args, **kwargs)
    path = _DISK[0] / f"{key}.npz"
    with open(_DISK[0] / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.exists():
            return pbdqp.Skill.load(path)
        skill = _real_learn(demos, *args, **kwargs)
        skill.save(path)
        return skill


def demonstrations_key(demos, args: tuple, kwargs: dict) -> str:
    """A digest of everything ``learn(demos, *args, **kwargs)`` reads: the demonstrations' arrays
    (their bytes, shapes and dtypes), frames and meta, and the arguments."""
    digest = hashlib.blake2b(digest_size=16)
    arrays = [demos.t, demos.theta, demos.x, demos.h, demos.objects] + [demos.frames[k] for k in sorted(demos.frames)]
    for a in arrays:
        a = np.ascontiguousarray(a)
        digest.update(f"{a.shape}{a.dtype}".encode())
        digest.update(a.tobytes())
    digest.update(json.dumps([sorted(demos.frames), demos.meta, repr(args), sorted(kwargs.items(), key=str)],
                             sort_keys=True, default=repr).encode())
    return digest.hexdigest()


def learn_once(demos, *args, **kwargs):
    """:func:`pbdqp.learn`'s skill of these demonstrations and arguments, learned at the first call
    in this process and the same object after (anything that is not a DemoSet goes to the real
    ``learn``, which refuses it)."""
    if not isinstance(demos, pbdqp.DemoSet):
        return _real_learn(demos, *args, **kwargs)
    key = demonstrations_key(demos, args, kwargs)
    if key not in _SKILLS:
        _SKILLS[key] = _learned_or_loaded(key, demos, args, kwargs)
    return _SKILLS[key]


@contextlib.contextmanager
def learning_shared():
    """While inside, ``pbdqp.learn`` is :func:`learn_once` (the code under it that reads
    ``pbdqp.learn`` when it runs: the command line's ``from . import learn``, an example's
    ``pbdqp.learn`` or ``from pbdqp import learn``)."""
    import pytest  # here: the benchmarks import this module (tests/transport.py) without pytest installed

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(pbdqp, "learn", learn_once)
        yield


@cache
def learned(name: str):
    """(task, skill): the shipped task ``name`` (:func:`pbdqp.scenes.load`) and its skill learned
    from its demonstrations with the defaults (the one :func:`learning_shared` gives for them)."""
    task = load(name)
    return task, learn_once(task.demos)

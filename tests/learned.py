"""Skills learned once per test process, shared by every test that reads them.

Learning is deterministic (``learn(..., seed=0)``), and the tests only read a skill (what they
cache on it, its targets and weights, is what every reproduction caches on it in a user's process
too), so one learning per set of demonstrations serves them all: :func:`learned` for the shipped
tasks, and :func:`learning_shared` for code that calls :func:`pbdqp.learn` itself — the command
line run in the test's process (tests/commands.py), the examples, README's tour. Without it, the
same demonstrations were learned up to nine times in one test process (measured on 2026-12-24:
60 s of the suite's 118 s of learning, its two workers summed).

What each shared learning stands for is tested where it is learned first and in the tests of
:mod:`pbdqp.learning`, which call the real ``learn`` every time.
"""

import contextlib
from functools import cache
import hashlib
import json

import numpy as np

import pbdqp
from pbdqp.scenes import load

_real_learn = pbdqp.learn
_SKILLS: dict = {}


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
        _SKILLS[key] = _real_learn(demos, *args, **kwargs)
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

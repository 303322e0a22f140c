"""The compile lock (pbdqp.control.kernels.cache_lock): one holder at a time, the others wait for it."""

import threading
import time

import pytest

from pbdqp.control.kernels import cache_lock

pytestmark = pytest.mark.skipif(cache_lock.lock_path() is None, reason="no compile lock here (no fcntl, or numba's cache folder unknown)")


def test_a_second_holder_waits_until_the_first_has_finished(tmp_path):
    """Two holders open the lock file separately, as two processes do (flock locks an open file, so
    two opens in one process exclude each other like two processes): while the first holds it the
    lock is busy, and the second's block starts only after the first's has ended. The lock is a
    file of the test's own: the shared one may be held by another test worker compiling."""
    path = tmp_path / cache_lock.LOCK_NAME
    events, held, release = [], threading.Event(), threading.Event()

    def first():
        with cache_lock.compiling(path=path) as got:
            assert got
            events.append("first in")
            held.set()
            release.wait(10)
            events.append("first out")

    thread = threading.Thread(target=first)
    thread.start()
    assert held.wait(10)
    assert cache_lock.busy(path)
    with cache_lock.compiling(wait=False, path=path) as got:
        assert not got  # not waiting: told it is taken
    def second():
        with cache_lock.compiling(path=path):
            events.append("second in")

    waiter = threading.Thread(target=second)
    waiter.start()
    time.sleep(0.2)
    assert events == ["first in"]  # the second is waiting
    release.set()
    thread.join(10)
    waiter.join(10)
    assert events == ["first in", "first out", "second in"]
    assert not cache_lock.busy(path)  # released: nothing left held

import numpy as np
import pytest

from pbdqp import Robot

from learned import keep_on_disk, learning_shared


def pytest_configure(config):
    """Learned skills kept in pytest's cache folder (tests/learned.py), when pytest has its cache; the
    controlling process (not a test worker) removes the skills of former code."""
    cache = getattr(config, "cache", None)
    if cache is not None:
        keep_on_disk(cache.mkdir("pbdqp-skills"), prune=not hasattr(config, "workerinput"))


@pytest.fixture(scope="session")
def hoap2():
    return Robot.hoap2()


@pytest.fixture
def shared_learning():
    """``pbdqp.learn`` learns each set of demonstrations once per test process during the test
    (:func:`learned.learning_shared`): for tests that run code which learns the shipped tasks itself."""
    with learning_shared():
        yield


@pytest.fixture
def rng():
    return np.random.default_rng(12345)

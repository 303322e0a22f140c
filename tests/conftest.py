import numpy as np
import pytest

from pbdqp import Robot

from learned import learning_shared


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

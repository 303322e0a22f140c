import numpy as np
import pytest

from pbdqp import Robot


@pytest.fixture(scope="session")
def hoap2():
    return Robot.hoap2()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)

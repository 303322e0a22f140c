import numpy as np
import pytest

from steps import random_step


@pytest.fixture(scope="module")
def random_steps():
    rng = np.random.default_rng(2007)
    return [random_step(rng) for _ in range(1000)]

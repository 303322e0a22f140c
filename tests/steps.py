"""Random well-posed controller steps of the paper's shapes, shared by the step tests."""

import numpy as np

from pbdqp.qp import StepProblem, Task


class FixedTask(Task):
    """A task whose residual does not depend on the state."""

    def __init__(self, M, c, W):
        self.M, self.c, self.W = M, c, W

    def residual(self, state):
        return self.M, self.c, self.W


class FakeState:
    """A state that only says the size of u (all a FixedTask stack needs)."""

    def __init__(self, n_u):
        self.n_u = n_u


def spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T + 0.1 * np.eye(n))


def random_step(rng, D_theta=4, D_x=4, D_y=4):
    """A well-posed step of the paper's shapes: J (D_x, D_θ), A^z (D_y, D_x), SPD weights."""
    J = rng.normal(size=(D_x, D_theta)) * 0.2
    Az = rng.normal(size=(D_y, D_x))
    W = [spd(rng, D_theta, 10 ** rng.uniform(0, 3)), spd(rng, D_x, 10 ** rng.uniform(0, 4)), spd(rng, D_y, 10 ** rng.uniform(0, 4))]
    c = [rng.normal(size=D_theta) * 0.05, rng.normal(size=D_x) * 0.01, rng.normal(size=D_y) * 0.01]
    return J, Az, c, W


def step_problem(J, Az, c, W):
    D = J.shape[1]
    return StepProblem([FixedTask(np.eye(D), c[0], W[0]), FixedTask(J, c[1], W[1]), FixedTask(Az @ J, c[2], W[2])])

"""The batched rollout equals per-context reproductions (with and without active limits), on the clock
(phase=False: the step's arithmetic; paced batches are tests/control/test_phase.py's)."""

import numpy as np
import pytest

from pbdqp import reproduce
from pbdqp.qp import JointLimits
from pbdqp.control.batch import reproduce_batch


@pytest.mark.parametrize("space", ["latent", "joint"])
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_batch_equals_per_context(bucket, hoap2, rng, space, draw_contexts):
    task, skill = bucket
    O = draw_contexts(task, hoap2, 6, rng)
    batch = reproduce_batch(skill, hoap2, O, space=space, phase=False)
    assert batch.theta.shape == (6, 100, 9) and batch.H.shape == (6, 100)
    for b, o in enumerate(O):
        one = reproduce(skill, hoap2, o, space=space, engine="python", phase=False)  # pinocchio, step by step
        np.testing.assert_allclose(batch.theta[b], one.theta, atol=1e-9)
        np.testing.assert_allclose(batch.x[b], one.x, atol=1e-9)
        np.testing.assert_allclose(batch.H[b], one.H, rtol=1e-7, atol=1e-9)
        np.testing.assert_array_equal(batch.h[b], one.h)  # the gripper at each context's phase


@pytest.mark.parametrize("space", ["latent", "joint"])
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_batch_with_active_limits_equals_per_context_qp(bucket, hoap2, rng, space, draw_contexts):
    task, skill = bucket
    O = draw_contexts(task, hoap2, 8, rng)
    free = reproduce_batch(skill, hoap2, O, space=space, phase=False)
    lower, upper = hoap2.lower.copy(), hoap2.upper.copy()
    j = int(np.argmax(free.theta.max(axis=(0, 1)) - free.theta.min(axis=(0, 1))))  # the most used joint
    upper[j] = np.percentile(free.theta[:, :, j], 70)
    limits = [JointLimits(lower=lower, upper=upper)]
    batch = reproduce_batch(skill, hoap2, O, solver="daqp", space=space, constraints=limits, phase=False)
    assert batch.n_constrained.sum() > 0
    assert np.all(batch.theta[:, :, j] <= upper[j] + 1e-7)
    for b, o in enumerate(O):
        one = reproduce(skill, hoap2, o, solver="daqp", space=space, constraints=limits, phase=False)
        np.testing.assert_allclose(batch.theta[b], one.theta, atol=1e-6)


def test_batch_bad_shapes(bucket, hoap2):
    task, skill = bucket
    with pytest.raises(ValueError, match="object_positions must be"):
        reproduce_batch(skill, hoap2, np.zeros((4, 5)))
    with pytest.raises(ValueError, match="analytic solver handles no constraints"):
        reproduce_batch(skill, hoap2, np.zeros((4, 3)), solver="analytic", constraints=[JointLimits()])


@pytest.mark.parametrize("space", ["latent", "joint"])
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_numba_engine_equals_numpy_engine(bucket, hoap2, rng, space, draw_contexts):
    task, skill = bucket
    O = draw_contexts(task, hoap2, 40, rng)
    a = reproduce_batch(skill, hoap2, O, space=space, engine="numba")
    b = reproduce_batch(skill, hoap2, O, space=space, engine="numpy")
    # two contexts of these 40 part at a step where a joint limit's row becomes active, by 1.3e-7 (latent)
    # and 4.5e-7 rad (joint): the compiled active set and the numpy engine's backend decide it at their
    # own tolerances (measured 2026-12-24, also on the tree before the homing); the rest agree to 1e-9
    close = np.abs(a.theta - b.theta).max(axis=(1, 2)) <= 1e-9
    assert close.sum() >= len(O) - 2
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-6)
    np.testing.assert_allclose(a.H[close], b.H[close], rtol=1e-7, atol=1e-9)
    with pytest.raises(ValueError, match="numba engine runs the analytic and active_set solvers"):
        reproduce_batch(skill, hoap2, O, solver="daqp", constraints=[JointLimits()], engine="numba")
    with pytest.raises(ValueError, match="engine must be"):
        reproduce_batch(skill, hoap2, O, engine="cuda")

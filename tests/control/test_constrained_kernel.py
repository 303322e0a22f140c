"""The constrained step inside the compiled rollout equals the Python QP path with daqp, for one
context and for batches, keeps every posture inside the limits, and reports infeasibility alike."""

import numpy as np
import pytest

from pbdqp import InfeasibleStepError, reproduce, reproduce_batch
from pbdqp.qp import Constraint, HalfSpace, JointLimits, LinearInequality, VelocityLimits
from pbdqp.scenes import grasp_points
from learned import learned

pytest.importorskip("numba")


@pytest.fixture(scope="module")
def chess(hoap2):
    task, skill = learned("chess")
    free = reproduce(skill, hoap2, grasp_points(task.scene, task.scene["object"]["position"], hoap2), space="joint", limits=False)
    span = free.theta.max(0) - free.theta.min(0)
    narrow = JointLimits(lower=np.maximum(hoap2.lower, free.theta.min(0) + 0.15 * span),
                         upper=np.minimum(hoap2.upper, free.theta.max(0) - 0.15 * span))
    return task, skill, narrow


def constraint_sets(hoap2, narrow, free_min_z):
    G = np.zeros((2, 9))
    G[0, 4], G[1, 4] = 1.0, -1.0
    return {
        "robot limits": [JointLimits(hoap2)],
        "narrowed limits": [narrow],
        "limits + velocity": [narrow, VelocityLimits(1.0)],
        "limits + table + elbow step": [JointLimits(hoap2), HalfSpace("r_hand", [0, 0, 1], free_min_z + 0.004),
                                        LinearInequality(G, [0.01, 0.01])],
    }


@pytest.mark.parametrize("which", ["robot limits", "narrowed limits", "limits + velocity", "limits + table + elbow step"])
@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
def test_compiled_rollout_equals_daqp(chess, hoap2, which):
    task, skill, narrow = chess
    o = grasp_points(task.scene, task.scene["test"]["positions"][1], hoap2)
    free = reproduce(skill, hoap2, o, space="joint", limits=False)
    constraints = constraint_sets(hoap2, narrow, free.x[:, 2].min())[which]
    fast = reproduce(skill, hoap2, o, space="joint", constraints=constraints, limits=False)
    assert fast.stats["engine"] == "numba" and fast.solver == "active_set"
    slow = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=constraints, limits=False)
    np.testing.assert_allclose(fast.theta, slow.theta, atol=1e-6)
    assert fast.stats["n_active"].sum() > 0
    box = [c for c in constraints if c.posture_bounds(hoap2) is not None]
    for c in box:
        lo, hi = c.posture_bounds(hoap2)
        start_ok = np.all(fast.theta[1:] >= lo - 1e-9) and np.all(fast.theta[1:] <= hi + 1e-9)
        assert start_ok


@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
def test_compiled_batch_with_limits_equals_per_context(chess, hoap2, rng):
    task, skill, narrow = chess
    centre = np.array(task.scene["object"]["position"])
    O = np.array([grasp_points(task.scene, p, hoap2) for p in centre + rng.uniform(-1, 1, (12, 3)) * [0.03, 0.03, 0]])
    batch = reproduce_batch(skill, hoap2, O, space="joint", constraints=[narrow], limits=False)
    lo, hi = narrow.posture_bounds(hoap2)
    assert np.all(batch.theta[:, 1:] >= lo - 1e-9) and np.all(batch.theta[:, 1:] <= hi + 1e-9)
    assert batch.n_constrained.sum() > 0
    for b in range(0, 12, 3):
        one = reproduce(skill, hoap2, O[b], solver="daqp", space="joint", constraints=[narrow], limits=False)
        N = len(one.theta)  # a context that ended before the longest holds its last posture
        np.testing.assert_allclose(batch.theta[b, :N], one.theta, atol=1e-6)
        np.testing.assert_array_equal(batch.theta[b, N:], np.broadcast_to(batch.theta[b, N - 1], batch.theta[b, N:].shape))
    numpy = reproduce_batch(skill, hoap2, O, solver="daqp", space="joint", constraints=[narrow], engine="numpy", limits=False)
    np.testing.assert_allclose(batch.theta, numpy.theta, atol=1e-6)


def test_infeasible_steps_are_named_like_the_python_path(chess, hoap2):
    task, skill, _ = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    G = np.zeros((1, 9))
    G[0, 0] = -1.0
    push = LinearInequality(G, [-0.5], name="TorsoPush")  # θ̇_torso ≥ 0.5 rad per step: beyond the limit
    for solver in ("auto", "daqp"):
        with pytest.raises(InfeasibleStepError, match=r"step \d+ of 99: .*constraints: JointLimits, TorsoPush"):
            reproduce(skill, hoap2, o, solver=solver, space="joint", constraints=[JointLimits(hoap2), push], limits=False)


def test_a_users_constraint_takes_the_python_path_with_the_same_solver(chess, hoap2):
    class Elbow(Constraint):
        name = "Elbow"

        def inequalities(self, state):
            return -state.S[4:5], np.array([state.theta[4] + 0.5])  # θ_elbow ≥ −0.5

    task, skill, _ = chess
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    rep = reproduce(skill, hoap2, o, space="joint", constraints=[JointLimits(hoap2), Elbow()], limits=False)
    assert rep.solver == "active_set" and "engine" not in rep.stats
    assert rep.theta[1:, 4].min() >= -0.5 - 1e-9


def test_the_kernel_asks_each_constraint_what_its_class_answers(hoap2):
    """constraint_parts asks only the protocol methods a Constraint subclass overrides (the base
    answers None to each), every method of an object that is not a Constraint, and finds the same
    parts either way; a subclass answering two of them needs the Python path (None)."""
    from pbdqp.control.kernels.rows import PROTOCOL, constraint_parts, protocol_of

    class Slow(Constraint):  # a user's speed bound, answered through the protocol
        def step_bounds(self, robot):
            return np.full(robot.n_joints, 0.5)

    class Duck:  # not a Constraint: every method is asked
        name = "duck"

        def __getattr__(self, method):
            return (lambda robot: (hoap2.lower, hoap2.upper)) if method == "posture_bounds" else (lambda arg: None)

    class Both(JointLimits):
        def step_bounds(self, robot):
            return np.full(robot.n_joints, 0.5)

    assert protocol_of(Slow) == (("step", "step_bounds"),) and protocol_of(Duck) == PROTOCOL
    assert protocol_of(JointLimits) == (("posture", "posture_bounds"),)
    (kind, value), = constraint_parts([Slow()], hoap2, 9)
    assert kind == "step" and np.array_equal(value, np.full(9, 0.5))
    (kind, value), = constraint_parts([Duck()], hoap2, 9)
    assert kind == "posture" and value[0] is hoap2.lower
    assert constraint_parts([Both(hoap2)], hoap2, 9) is None

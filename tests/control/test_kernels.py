"""The batched rollout equals per-context reproductions (with and without active limits)."""

import numpy as np
import pytest

from pbdqp import reproduce
from pbdqp.control.batch import reproduce_batch


@pytest.mark.parametrize("space", ["latent", "joint"])
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_reproduce_kernel_equals_python_steps(bucket, hoap2, rng, space, draw_contexts):
    task, skill = bucket
    for o in draw_contexts(task, hoap2, 5, rng):
        fast = reproduce(skill, hoap2, o, space=space, phase=False)
        assert fast.stats.get("engine") == "numba"
        slow = reproduce(skill, hoap2, o, space=space, engine="python", phase=False)
        np.testing.assert_allclose(fast.theta, slow.theta, atol=1e-9)
        np.testing.assert_allclose(fast.x, slow.x, atol=1e-9)
        np.testing.assert_allclose(fast.H, slow.H, rtol=1e-7, atol=1e-9)


def test_kernel_normal_equations_equal_the_one_formula(rng):
    """The compiled step (kernels.step_normal_equations: P's hand term as KᵀK through the factor of
    W_hand, b's through A^x g) = pbdqp.qp.lagrange.normal_equations with Mₓ = A^xᵀ J̃S formed, at a
    whole step and between two (W_hand blended, its two factors stacked)."""
    from pbdqp.control.kernels.algebra import step_normal_equations
    from pbdqp.control.kernels.phase import stack_factors
    from pbdqp.qp.lagrange import hand_factor, normal_equations

    for _ in range(50):
        Dt, Dx, Dy, nu = rng.integers(1, 6, 4)
        nx = Dx + int(rng.integers(0, 3))  # the latent hand space may be smaller than the hands'
        spd = lambda d: (lambda A: A @ A.T + np.eye(d))(rng.normal(size=(d, d)))  # noqa: E731
        P_const, W_x, W_hands = spd(nu), spd(Dx), np.stack([spd(Dx), spd(Dx)])
        W_hands[1] = W_hands[1] - np.linalg.eigvalsh(W_hands[1])[0] * np.eye(Dx)  # semidefinite: a zero eigenvalue
        A_x = np.linalg.qr(rng.normal(size=(nx, Dx)))[0]
        WM_theta, AzW_y, JS = rng.normal(size=(Dt, nu)), rng.normal(size=(Dx, Dy)), rng.normal(size=(nx, nu))
        c1, c2, c4 = rng.normal(size=Dt), rng.normal(size=Dx), rng.normal(size=Dy)
        RA = np.ascontiguousarray(hand_factor(W_hands, A_x))
        Mx = A_x.T @ JS
        for a in (0.0, float(rng.uniform(0.01, 0.99))):
            P, q = np.empty((nu, nu)), np.empty(nu)
            if a == 0.0:
                factor = RA[0]
            else:
                factor = np.empty((2 * Dx, nx))
                stack_factors(RA, 0, a, factor)
            step_normal_equations(P_const, WM_theta, W_x, AzW_y, np.ascontiguousarray(A_x), factor, JS, c1, c2, c4, np.empty(Dx),
                                  np.empty(nx), np.empty((2 * Dx, nu)), P, q)
            P_ref, q_ref = normal_equations(P_const, WM_theta, W_x, (1 - a) * W_hands[0] + a * W_hands[1], AzW_y, Mx, c1, c2, c4)
            np.testing.assert_allclose(P, P_ref, rtol=1e-12, atol=1e-11)
            np.testing.assert_allclose(q, q_ref, rtol=1e-12, atol=1e-11)


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_kernel_refuses_an_indefinite_step_like_the_python_path(bucket, hoap2, rng, monkeypatch, tmp_path, draw_contexts):
    """A non-positive pivot is an InfeasibleStepError naming the step in both engines, never NaN."""
    from pbdqp import InfeasibleStepError, Skill
    from pbdqp.qp import lagrange

    task, skill = bucket
    skill = Skill.load(skill.save(tmp_path / "skill.npz"))  # a fresh skill: no step weights kept yet
    o = draw_contexts(task, hoap2, 1, rng)[0]
    original = lagrange.StepWeights.__init__

    def indefinite(self, tg, space):
        original(self, tg, space)
        self.P_const = self.P_const - 1e12 * np.eye(self.P_const.shape[1])[None]

    monkeypatch.setattr(lagrange.StepWeights, "__init__", indefinite)
    for engine in ("auto", "python"):
        with pytest.raises(InfeasibleStepError, match=r"step 1 of 99: .*not positive definite"):
            reproduce(skill, hoap2, o, engine=engine)
    with pytest.raises(InfeasibleStepError, match="context 0, step 1 of 99"):
        reproduce_batch(skill, hoap2, draw_contexts(task, hoap2, 3, rng), engine="numba")


def test_serial_and_parallel_kernels_agree(bucket, hoap2, rng, draw_contexts):
    from pbdqp.control import kernels
    from pbdqp.control.metric import targets
    from pbdqp.control.plan import skill_plan
    from pbdqp.control.prepared import start_posture
    from pbdqp.qp import DecisionSpace, StepWeights

    task, skill = bucket
    tg = targets(skill)
    weights = StepWeights(tg, DecisionSpace("joint", tg.A["theta"], 1e4))
    O = draw_contexts(task, hoap2, 4, rng)
    start = start_posture(skill_plan(skill, hoap2.hand_names, tg.max_precision).start, hoap2, None)
    serial = kernels.rollout_contexts(tg, weights, hoap2.tree, start, O, parallel=False)
    parallel = kernels.rollout_contexts(tg, weights, hoap2.tree, start, O, parallel=True)
    for a, b in zip(serial, parallel):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ["chess", "chess_goal"])
def test_H_read_after_the_rollout_is_the_one_the_rollout_writes(name):
    """reproduce()'s compiled rollout leaves H to its first read (pbdqp.control.kernels.postures_metric):
    read, it is the H the same rollout writes when asked to (reproduce_batch's, metric=True), bit for
    bit, for an object 5 cm beyond the farthest test position (paced: the phase waits, targets between
    whole steps) on the paper's skill and on a task-frames one; the numpy formula of eq. 12
    (step_costs) agrees; and postures the caller changed before reading it do not change it."""
    import warnings

    from learned import learned
    from pbdqp.control.context import context, frame_views
    from pbdqp.control.metric import step_costs, targets
    from pbdqp.scenes import grasp_points
    from pbdqp.util.on_read import OnRead

    task, skill = learned(name)
    robot = task.robot
    o = grasp_points(task.scene, np.add(task.scene["test"]["positions"][-1], [0.05, 0.0, 0.0]), robot)
    frames = {"goal": task.demos.frames["goal"][0]} if skill.frames is not None else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # outside the demonstrations: said, expected
        rep = reproduce(skill, robot, o, frames=frames)
        batch = reproduce_batch(skill, robot, o[None], frames=None if frames is None else {"goal": frames["goal"][None]})
    assert rep.stats["engine"] == "numba" and isinstance(rep.__dict__["_H"], OnRead)  # not computed yet
    assert not np.all(rep.phase == np.rint(rep.phase))  # the phase waited: targets between whole steps
    numpy_H = step_costs(targets(skill).at(rep.phase), rep.theta, rep.x, rep.y)
    # y: the rollout's own x − o for the paper's skill, the frames' views of x otherwise (eq. 1), bit for bit
    np.testing.assert_array_equal(rep.y, frame_views(rep.x, context(skill, robot.n_hands, o, frames)))
    rep.theta[:] = 0.0  # the caller's own use of the arrays
    rep.x[:] = 0.0
    N = len(rep.phase)
    np.testing.assert_array_equal(batch.phase[0, :N], rep.phase)
    np.testing.assert_array_equal(rep.H, batch.H[0, :N])
    np.testing.assert_allclose(rep.H, numpy_H, rtol=1e-11, atol=1e-11)  # two orders of summation of the quadratic forms
    assert rep.H is rep.H  # computed once, then kept

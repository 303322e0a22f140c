"""Whole-horizon optimisation: casadi kinematics against pinocchio, and never worse than greedy."""

import numpy as np
import pytest

from pbdqp import optimize_trajectory, reproduce
from pbdqp.qp import Constraint, HalfSpace, JointLimits, LinearInequality, VelocityLimits
from pbdqp.scenes import grasp_points
from learned import learned


@pytest.fixture(scope="module")
def skills():
    return {name: learned(name) for name in ("chess", "bucket")}


@pytest.mark.parametrize("name", ["chess", "bucket"])
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_horizon_never_worse_than_greedy(skills, hoap2, name):
    """One hand (chess) and two (bucket), each at its centre and its farthest test position (bucket's
    lies outside the demonstrations, where the greedy controller misses the grasp by 35 mm);
    sugar_right, one hand like chess and outside like bucket, was dropped for time (17 s) as the
    same case. On the clock (phase=False: the greedy start by another backend than the horizon's
    daqp is the same motion to 1e-9 only there; a paced start is tests/control/test_phase.py's)."""
    task, skill = skills[name]
    positions = task.scene["test"]["positions"]
    # the first test position (the demonstrated centre: both methods) and the last (the farthest
    # out); the ones between are more of the same inside the spread, covered by the greedy tests
    for k, p in enumerate([positions[0], positions[-1]]):
        o = grasp_points(task.scene, p, hoap2)
        methods = ("qp", "nlp") if k == 0 else ("qp",)
        for method in methods:
            rep = optimize_trajectory(skill, hoap2, o, method=method, space="joint", phase=False)
            greedy = reproduce(skill, hoap2, o, space="joint", phase=False)
            H_greedy = greedy.H[1:].sum()
            assert rep.stats["H_greedy"] == pytest.approx(H_greedy, rel=1e-9)
            assert rep.stats["objective"] <= rep.stats["objective_greedy"] * (1 + 1e-9)
            assert rep.H[1:].sum() <= H_greedy * (1 + 1e-6) + 1e-9, (name, p, method)
            assert rep.theta.shape == greedy.theta.shape and np.all(np.isfinite(rep.H))


@pytest.mark.parametrize("method", ["qp", "nlp"])
def test_horizon_with_active_limits_is_strictly_better(skills, hoap2, method):
    task, skill = skills["chess"]
    o = grasp_points(task.scene, task.scene["test"]["positions"][1], hoap2)
    free = reproduce(skill, hoap2, o, space="joint")
    lower, upper = hoap2.lower.copy(), hoap2.upper.copy()
    upper[4] = np.percentile(free.theta[:, 4], 60)  # the right elbow may not bend as demonstrated
    constraints = [JointLimits(lower=lower, upper=upper), VelocityLimits(2.0)]
    greedy = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=constraints)
    rep = optimize_trajectory(skill, hoap2, o, method=method, space="joint", constraints=constraints)
    assert np.all(rep.theta <= upper + 1e-7) and np.all(rep.theta >= lower - 1e-7)
    assert np.all(np.abs(np.diff(rep.theta, axis=0)) <= 2.0 * (skill.t[1] - skill.t[0]) + 1e-7)
    assert rep.H[1:].sum() < 0.95 * greedy.H[1:].sum()


def test_horizon_half_space(skills, hoap2):
    task, skill = skills["chess"]
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    free = reproduce(skill, hoap2, o, space="joint")
    height = free.x[:, 2].min() + 0.003
    table = [HalfSpace("r_hand", [0, 0, 1], height), VelocityLimits(1.0)]
    rep = optimize_trajectory(skill, hoap2, o, method="nlp", space="joint", constraints=table)
    assert rep.x[1:, 2].min() >= height - 1e-5  # exact kinematics: the plane holds at every step (ipopt tolerance)
    greedy = reproduce(skill, hoap2, o, solver="daqp", space="joint", constraints=table)
    assert rep.H[1:].sum() < greedy.H[1:].sum()


class TorsoCap(Constraint):
    """A user's own posture constraint: torso pitch ≤ cap (rows in u at the state's θ)."""

    name = "TorsoCap"

    def __init__(self, cap):
        self.cap = cap

    def inequalities(self, state):
        return state.S[:1], np.array([self.cap - state.theta[0]])


@pytest.mark.parametrize("method", ["qp", "nlp"])
def test_a_users_own_constraints_reach_the_horizon(skills, hoap2, method):
    task, skill = skills["chess"]
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    free = reproduce(skill, hoap2, o, space="joint")
    cap = free.theta[:, 0].max() - 0.05  # below the torso bend the free motion uses
    step = 0.004  # |Δθ_elbow| per step, as a LinearInequality on u (a bound on the step)
    G = np.zeros((2, 9))
    G[0, 4], G[1, 4] = 1.0, -1.0
    constraints = [TorsoCap(cap), LinearInequality(G, [step, step])]
    rep = optimize_trajectory(skill, hoap2, o, method=method, space="joint", constraints=constraints)
    assert rep.theta[1:, 0].max() <= cap + 1e-6
    assert np.abs(np.diff(rep.theta[:, 4])).max() <= step + 1e-6
    assert rep.stats["objective"] <= rep.stats["objective_greedy"]
    # the SQP ends converged, not on a failed QP (casadi's osqp, the former default, stopped here at
    # its iteration limit in the second QP, the objective 3.4× the optimum piqp, daqp and osqp agree on)
    assert method == "nlp" or rep.stats["status"].startswith("converged"), rep.stats["status"]


def test_solver_is_the_keyword_of_every_entry_point(skills, hoap2):
    """optimize_trajectory's QP backend is ``solver=`` as in reproduce, reproduce_batch and the
    Controller; its former name qp_solver= is deprecated, and both at once are refused."""
    import inspect

    task, skill = skills["chess"]
    assert inspect.signature(optimize_trajectory).parameters["solver"].default == "piqp"
    with pytest.raises(TypeError, match="solver= .qp_solver= is its former name., not both"):
        optimize_trajectory(skill, hoap2, task.demos.objects[0], solver="hpipm", qp_solver="osqp")
    with pytest.raises(ValueError, match="unknown or uninstalled QP solver 'piqq'.*piqp"):
        optimize_trajectory(skill, hoap2, task.demos.objects[0], solver="piqq")


def test_bad_method(skills, hoap2):
    task, skill = skills["chess"]
    with pytest.raises(ValueError, match="method must be one of"):
        optimize_trajectory(skill, hoap2, [0.1, -0.08, -0.05], method="magic")


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_the_horizon_qp_is_the_first_sqp_step(skills, hoap2):
    """horizon_qp (the whole-horizon QP a user can hand to any backend, `pbdqp solvers`) is the QP of
    optimize_trajectory's first SQP iteration: solved by daqp (the dual active set, not the horizon's
    own interior point, piqp), its step from the greedy start is optimize_trajectory's after one
    iteration (a full step, accepted by the line search) to 1e-4 rad (piqp's interior point at 1e-11 and daqp
    4.3e-5 apart here, proxqp within 7e-7 of daqp: 2026-12-24); the rows hold at its solution."""
    from pbdqp.control.horizon import horizon_qp
    from pbdqp.qp.solvers import Solver

    task, skill = skills["chess"]
    o = grasp_points(task.scene, task.scene["test"]["positions"][-1], hoap2)
    problem = horizon_qp(skill, hoap2, o)
    greedy = reproduce(skill, hoap2, o, solver="daqp")
    n = hoap2.n_joints
    assert problem.P.shape == ((len(greedy.theta) - 1) * n,) * 2 and problem.G.shape[1] == problem.P.shape[0]
    delta = Solver("daqp").solve(problem).u
    assert np.max(problem.G @ delta - problem.h) <= 1e-9
    one = optimize_trajectory(skill, hoap2, o, iterations=1)
    np.testing.assert_allclose(one.theta[1:] - greedy.theta[1:], delta.reshape(-1, n), atol=1e-4)
    assert np.abs(delta).max() > 1e-3  # the step is not nothing: the comparison has teeth


def test_once_piqp_finds_no_solution_the_later_iterations_go_to_the_fallback(skills, hoap2, monkeypatch):
    """piqp given one interior-point iteration (real piqp, a real failure: its status is not
    solved) finds no solution of the first SQP iteration's QP; clarabel answers it and every
    iteration's QP after it: piqp is asked once (each backend the SQP asks is recorded, the real one
    then solving), where it would spend its whole budget on every QP; the status says so, and the
    motion is clarabel's own from the start (the same objective, 1e-6 relative)."""
    from pbdqp.control import horizon

    asked = []

    class Recorded(horizon.Solver):
        def __init__(self, name, *args, **kwargs):
            asked.append(name)
            super().__init__(name, *args, **kwargs)

    task, skill = skills["chess"]
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    monkeypatch.setitem(horizon.HORIZON_SETTINGS, "piqp", {"max_iter": 1})
    monkeypatch.setattr(horizon, "Solver", Recorded)
    rep = optimize_trajectory(skill, hoap2, o, solver="piqp")
    n = len(asked) - 1  # the QPs clarabel answered
    assert asked == ["piqp"] + ["clarabel"] * n and n >= 2, asked
    assert f"piqp found no solution of the QP of iteration 0; clarabel answered it and the {n - 1} after it" in rep.stats["status"]
    monkeypatch.undo()
    by_clarabel = optimize_trajectory(skill, hoap2, o, solver="clarabel")
    assert rep.stats["objective"] == pytest.approx(by_clarabel.stats["objective"], rel=1e-6)

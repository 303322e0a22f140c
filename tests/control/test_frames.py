"""Task-parameterized reproduction: the posed targets weigh the hands by the product of the frames'
Gaussians (checked against a direct computation), every path (compiled, Python, batch, Controller,
horizon) agrees when frames turn, and bad frames are refused by name."""

import numpy as np
import pytest

from pbdqp import Controller, optimize_trajectory, reproduce, reproduce_batch
from pbdqp.control.context import context, frame_views
from pbdqp.control.metric import precision, step_costs, targets
from pbdqp.learning.frames import yaw_transform
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points
from learned import learned


@pytest.fixture(scope="module")
def goal_task():
    return learned("chess_goal")


@pytest.fixture(scope="module")
def turned_task():
    return learned("chess_turned")


def poses(task, rng, yaw=0.0):
    """A random object pose inside the demonstrated spread (and a goal frame pose if the task has one)."""
    c = np.array(task.scene["object"]["position"])
    p = c + rng.uniform(-0.8, 0.8, 3) * np.array(task.scene["object"]["spread"])
    frames = {"object": yaw_transform(p, yaw)}
    for name, f in task.scene.get("frames", {}).items():
        frames[name] = yaw_transform(np.array(f["position"]) + rng.uniform(-0.8, 0.8, 3) * np.array(f["spread"]), yaw / 2)
    return p, frames


def test_the_hand_weights_are_the_product_of_the_frames_gaussians(goal_task, hoap2, rng):
    """Σ_f (ξ_f(x) − ξ̂_f)ᵀ W_f (ξ_f(x) − ξ̂_f) over the posed frames is, in the hand positions x, the
    Gaussian product of the frames' GMR Gaussians N(R μ_f + p_f, R Σ_f Rᵀ) (precision form, as the
    covariances have the PCA's rank): same precision, same mean."""
    task, skill = goal_task
    p, frames = poses(task, rng, yaw=0.3)  # both frames turned
    ctx = context(skill, hoap2.n_hands, grasp_points(task.scene, p, hoap2, yaw=0.3), frames)
    tg = targets(skill).posed(ctx.rotations[0])
    nh3 = 3 * hoap2.n_hands
    for j in (10, 45, 78):
        def cost(x):  # the y part of eq. 12 at step j, posed
            xi = tg.latent(np.zeros(hoap2.n_joints), x, ctx.origins[0])["y"] - tg.xi_hat["y"][j]
            return xi @ tg.W["y"][j] @ xi
        # its precision and mean from the quadratic: Hessian by differences of the exact quadratic
        x0 = rng.normal(0, 0.05, nh3)
        E = np.eye(nh3)
        Hess = np.array([[cost(x0 + E[a] + E[b]) - cost(x0 + E[a]) - cost(x0 + E[b]) + cost(x0) for b in range(nh3)]
                         for a in range(nh3)]) / 2
        grad = np.array([(cost(x0 + 1e-3 * E[a]) - cost(x0 - 1e-3 * E[a])) / 2e-3 for a in range(nh3)]) / 2
        mean_from_cost = x0 - np.linalg.solve(Hess, grad)
        # the product computed directly from the frames' references (frame coordinates)
        Lam, eta = np.zeros((nh3, nh3)), np.zeros(nh3)
        for f, name in enumerate(skill.frame_models):
            ref = skill.reference(name)
            T = frames[skill.frames[f]]
            Rb = np.kron(np.eye(hoap2.n_hands), T[:3, :3])
            origin = ctx.origins[0][f * nh3:(f + 1) * nh3]
            mu = Rb @ ref.mean[j] + origin
            Sigma = Rb @ ref.cov[j] @ Rb.T
            A = skill.models[name].pca.A
            L = Rb @ A @ precision(ref.latent_cov[j]) @ A.T @ Rb.T  # = pinv(Sigma) on its range
            np.testing.assert_allclose(L @ Sigma @ L, L, rtol=1e-6, atol=1e-6 * np.abs(L).max())
            Lam += L
            eta += L @ mu
        np.testing.assert_allclose(Hess, Lam, rtol=1e-6, atol=1e-6 * np.abs(Lam).max())
        np.testing.assert_allclose(mean_from_cost, np.linalg.solve(Lam, eta), atol=1e-8)


def test_posed_targets_on_world_offsets_equal_unposed_targets_on_frame_views(turned_task, hoap2, rng):
    task, skill = turned_task
    p, frames = poses(task, rng, yaw=-0.25)
    ctx = context(skill, hoap2.n_hands, None, frames)
    theta = rng.uniform(hoap2.lower, hoap2.upper, (skill.T, hoap2.n_joints))
    x = hoap2.hands(theta)
    unposed, posed = targets(skill), targets(skill).posed(ctx.rotations[0])
    a = step_costs(unposed, theta, x, frame_views(x, ctx))
    b = step_costs(posed, theta, x, x - ctx.origins[0])
    np.testing.assert_allclose(a, b, rtol=1e-10)
    assert targets(skill).posed(np.eye(3)[None]) is targets(skill).posed(np.eye(3)[None])  # made once


@pytest.mark.parametrize("space", ["latent", "joint"])
def test_every_path_agrees_when_frames_turn(goal_task, hoap2, rng, space):
    task, skill = goal_task
    cases = [poses(task, rng, yaw=y) for y in (0.0, 0.2, -0.3)]
    objects = np.array([grasp_points(task.scene, p, hoap2, yaw=[0.0, 0.2, -0.3][k]) for k, (p, _) in enumerate(cases)])
    batch_frames = {name: np.stack([f[name] for _, f in cases]) for name in cases[0][1]}
    for constraints in ([], [JointLimits(hoap2)]):
        single = [reproduce(skill, hoap2, o, space=space, frames=f, constraints=constraints, limits=False) for o, (_, f) in zip(objects, cases)]
        for rep in single:
            assert rep.stats["engine"] == "numba"
        python = reproduce(skill, hoap2, objects[1], space=space, frames=cases[1][1], constraints=constraints, engine="python",
                           solver="daqp" if constraints else "analytic", limits=False)
        np.testing.assert_allclose(python.theta, single[1].theta, atol=1e-9)
        np.testing.assert_allclose(python.H, single[1].H, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(python.y, single[1].y, atol=1e-9)
        for engine in ("numba", "numpy"):
            batch = reproduce_batch(skill, hoap2, objects, space=space, frames=batch_frames, constraints=constraints,
                                    engine=engine, solver="auto" if engine == "numba" else ("daqp" if constraints else "analytic"), limits=False)
            for b, rep in enumerate(single):
                np.testing.assert_allclose(batch.theta[b], rep.theta, atol=1e-8)
                np.testing.assert_allclose(batch.H[b], rep.H, rtol=1e-7, atol=1e-8)
    controller = Controller(skill, hoap2, space=space, limits=False)
    theta = [controller.reset(frames=cases[2][1])]  # the object's pose gives its grasp points
    while not controller.done:
        theta.append(controller.step(theta[-1]))
    np.testing.assert_allclose(np.array(theta), reproduce(skill, hoap2, objects[2], space=space, frames=cases[2][1], limits=False).theta,
                               atol=1e-12)


def test_the_horizon_takes_frames(turned_task, hoap2, rng):
    task, skill = turned_task
    p, frames = poses(task, rng, yaw=0.25)
    greedy = reproduce(skill, hoap2, None, space="joint", frames=frames, limits=False)
    rep = optimize_trajectory(skill, hoap2, None, method="qp", space="joint", iterations=3, frames=frames, limits=False)
    assert rep.stats["H_total"] <= rep.stats["H_greedy"] + 1e-9
    assert rep.H[1:].sum() <= greedy.H[1:].sum() + 1e-6
    np.testing.assert_allclose(rep.object_position, greedy.object_position)


def test_a_goal_that_moves_during_the_motion_is_followed(goal_task, hoap2, rng):
    """Closed loop with frames: the goal square moves 1.5 cm sideways while the piece is carried; the
    controller told each tick places the piece on where the goal is."""
    from pbdqp.scenes.evaluate import outcome

    task, skill = goal_task
    p, frames = poses(task, rng)
    moved = dict(frames, goal=frames["goal"].copy())
    moved["goal"][:3, 3] += [0.0, 0.015, 0.0]
    controller = Controller(skill, hoap2, space="joint", limits=False)
    theta = [controller.reset(frames=frames)]
    while not controller.done:
        a = np.clip((controller.j - 0.45 * skill.T) / (0.15 * skill.T), 0.0, 1.0)  # between 45 % and 60 %
        goal = frames["goal"].copy()
        goal[:3, 3] = (1 - a) * frames["goal"][:3, 3] + a * moved["goal"][:3, 3]
        theta.append(controller.step(theta[-1], frames={"goal": goal}))
    rep = reproduce(skill, hoap2, None, space="joint", frames=moved, limits=False)  # for its record; θ replaced below
    rep.theta, rep.x = np.array(theta), hoap2.hands(np.array(theta))
    res = outcome(rep, task.scene, hoap2)
    assert res["grasp_distance"]["r_hand"] <= 0.01 and res["goal_distance"]["r_hand"] <= 0.01, res
    stale = outcome(reproduce(skill, hoap2, None, space="joint", frames=frames, limits=False), task.scene, hoap2)
    stale_to_moved = np.linalg.norm(np.array(stale["object_final"]["r_hand"]) - moved["goal"][:3, 3])
    assert stale_to_moved > res["goal_distance"]["r_hand"] + 0.005  # the plan for the old goal misses the new one


def test_bad_frames_are_refused(goal_task, turned_task, hoap2, rng):
    task, skill = goal_task
    p, frames = poses(task, rng)
    o = grasp_points(task.scene, p, hoap2)
    with pytest.raises(ValueError, match=r"needs the pose of its frames \['goal'\]"):
        reproduce(skill, hoap2, o, limits=False)
    with pytest.raises(ValueError, match="unknown frames \\['gaol'\\]"):
        reproduce(skill, hoap2, o, frames={"gaol": frames["goal"], "goal": frames["goal"]}, limits=False)
    with pytest.raises(ValueError, match="disagrees with frames\\['object'\\] by 10.000 mm"):
        reproduce(skill, hoap2, o + [0.01, 0, 0] * hoap2.n_hands, frames=frames, limits=False)
    with pytest.raises(ValueError, match="rotation"):
        reproduce(skill, hoap2, o, frames=dict(frames, goal=np.diag([1.0, 1.0, -1.0, 1.0])), limits=False)
    with pytest.raises(ValueError, match="one 4×4 transform"):
        reproduce(skill, hoap2, o, frames=dict(frames, goal=np.stack([frames["goal"]] * 2)), limits=False)
    with pytest.raises(ValueError, match="3 poses for 2 contexts"):
        reproduce_batch(skill, hoap2, np.stack([o, o]), frames={"goal": np.stack([frames["goal"]] * 3)}, limits=False)
    paper = learned("chess")[1]
    with pytest.raises(ValueError, match="without task frames"):
        reproduce(paper, hoap2, o, frames={"object": frames["object"]}, limits=False)
    before = {k: v.copy() for k, v in frames.items()}
    reproduce(skill, hoap2, None, frames=frames, limits=False)
    for k in frames:
        np.testing.assert_array_equal(frames[k], before[k])  # nothing the user gave is modified


def test_a_frame_that_turns_between_ticks_re_poses_alike_in_both_engines(turned_task, hoap2, rng):
    task, skill = turned_task
    p, frames = poses(task, rng, yaw=0.1)
    runs = {}
    for engine in ("auto", "python"):
        controller = Controller(skill, hoap2, space="joint", engine=engine, limits=False)
        theta = [controller.reset(frames=frames)]
        while not controller.done:
            j = len(theta)
            turned = {"object": yaw_transform(p, 0.1 + 0.1 * min(j / 20, 1.0))} if j < 30 else None  # turns until step 20
            theta.append(controller.step(theta[-1], frames=turned))
        runs[controller.engine] = np.array(theta)
    np.testing.assert_allclose(runs["numba"], runs["python"], atol=1e-8)

"""The three experiments end to end (paper VII): teacher, Chess, Bucket, Sugar, maps, the command line."""


import numpy as np
import pytest

from pbdqp.errors import ExtrapolationWarning

from pbdqp import reproduce
from pbdqp.scenes.evaluate import outcome
from pbdqp.scenes.maps import boundary_y, cost_map, selection
from pbdqp.scenes.report import constraint_ratios
from pbdqp.scenes import available, grasp_points, load
from pbdqp.scenes.teacher import demonstrate, mirror_demos, teach
from learned import learn_once, learned


@pytest.fixture(scope="module")
def skills():
    return {name: learned(name) for name in ("chess", "bucket", "sugar_right", "sugar_left")}


@pytest.fixture(scope="module")
def papers_pca(skills):
    """name → the skill learned with the paper's PCA rule (variance 0.98 alone: length=None,
    angle=None), once per task for the two tests that read it (angle changes θ's PCA only; the x,
    y and h models the constraint ratios read are the same as with length=None alone)."""
    return {name: learn_once(task.demos, length=None, angle=None) for name, (task, _) in skills.items()}


def inside(task, p):
    centre = np.array(task.scene["object"]["position"])
    spread = np.array(task.scene["object"]["spread"])
    return np.all(np.abs(np.array(p) - centre) <= spread + 1e-12)


def outcomes(task, skill, robot, positions):
    return [outcome(reproduce(skill, robot, grasp_points(task.scene, p, robot), space="joint"), task.scene, robot)
            for p in positions]


def test_tasks_are_found():
    assert {"chess", "bucket", "sugar_left", "sugar_right"} <= set(available())
    with pytest.raises(ValueError, match="unknown task 'dance'; known tasks: .*chess"):
        load("dance")


def test_teacher_is_deterministic_and_tracks_its_keyframes(hoap2):
    scene = load("chess").scene
    a = teach(scene, hoap2, n=2, seed=3, T=40)
    b = teach(scene, hoap2, n=2, seed=3, T=40)
    np.testing.assert_array_equal(a.theta, b.theta)
    c = teach(scene, hoap2, n=2, seed=4, T=40)
    assert not np.allclose(a.theta, c.theta)
    t, theta, h, o, target = demonstrate(scene, hoap2, np.random.default_rng(0))
    assert np.allclose(np.diff(t), 1e-3)  # recorded at 1 kHz
    x = hoap2.hands(theta)
    assert np.linalg.norm(x - target, axis=1).max() < 3e-3  # tracking error, noise included
    closed = np.flatnonzero(h[:, 0])
    grasp = closed[0]
    assert np.linalg.norm(x[grasp, :3] - o[:3]) < 3e-3  # the hand closes at the piece
    assert h[:, 1].max() == 0  # the left hand never closes


def test_saved_demonstrations_have_the_papers_sizes():
    sizes = {name: load(name).demos.theta.shape for name in ("chess", "bucket", "sugar_left", "sugar_right")}
    assert sizes == {"chess": (7, 100, 9), "bucket": (7, 100, 9), "sugar_left": (4, 100, 9), "sugar_right": (4, 100, 9)}


def test_sugar_left_is_the_mirror_of_sugar_right(hoap2):
    right, left = load("sugar_right").demos, load("sugar_left").demos
    mirrored = mirror_demos(right, hoap2, load("sugar_left").scene)
    np.testing.assert_allclose(left.theta, mirrored.theta)
    np.testing.assert_allclose(left.x[:, :, 4], -right.x[:, :, 1])  # left hand y = − right hand y


def test_chess_grasps_and_moves_the_piece_two_squares(skills, hoap2):
    task, skill = skills["chess"]
    positions = [p for p in task.scene["test"]["positions"] if inside(task, p)]
    assert len(positions) >= 3
    for p, res in zip(positions, outcomes(task, skill, hoap2, positions)):
        assert res["grasp_distance"]["r_hand"] <= 0.01, (p, res)
        moved = np.array(res["object_final"]["r_hand"]) - np.array(p)
        assert abs(moved[0] - 0.08) <= 0.01 and np.linalg.norm(moved[1:]) <= 0.01, (p, moved)


def test_bucket_grasped_with_both_hands_and_brought_to_the_goal(skills, hoap2):
    task, skill = skills["bucket"]
    positions = [p for p in task.scene["test"]["positions"] if inside(task, p)]
    assert len(positions) >= 3
    for p, res in zip(positions, outcomes(task, skill, hoap2, positions)):
        assert max(res["grasp_distance"].values()) <= 0.01, (p, res)
        assert max(res["goal_distance"].values()) <= 0.01, (p, res)


def test_sugar_reaches_the_mouth(skills, hoap2):
    for name in ("sugar_right", "sugar_left"):
        task, skill = skills[name]
        positions = [p for p in task.scene["test"]["positions"] if inside(task, p)]
        for p, res in zip(positions, outcomes(task, skill, hoap2, positions)):
            final = np.array(list(res["object_final"].values())[0])
            assert np.linalg.norm(final - [0.03, 0.0, 0.15]) <= 0.01, (name, p, final)


@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_sugar_selection_boundary_on_the_symmetry_plane(skills, hoap2):
    right_task, right = skills["sugar_right"]
    left_task, left = skills["sugar_left"]
    n = 16  # an even grid: the grid points are symmetric about y = 0
    maps = {name: cost_map(skill, hoap2, right_task.scene | {"map": right_task.scene["map"], "object": task.scene["object"]}, n=n, progress=False)
            for name, (task, skill) in (("left", (left_task, left)), ("right", (right_task, right)))}
    left_better = selection(maps["left"], maps["right"])
    b = boundary_y(maps["left"].xs, maps["left"].ys, left_better)
    assert np.all(np.isfinite(b))
    assert np.max(np.abs(b)) <= 0.01
    ys = maps["left"].ys
    assert np.all(left_better[:, ys > 0.02]) and not np.any(left_better[:, ys < -0.02])


def test_learned_constraints_have_the_papers_shape(skills, papers_pca, hoap2):
    """With the paper's PCA rule (variance 0.98 alone) the covariances show the paper's constraints.
    (pbdqp's length floor keeps, for sugar, a fourth x component — the idle hand's spread of start
    positions — whose constant covariance leaks into the active hand's block and hides the ratio.)"""
    for name, (task, _) in skills.items():
        skill = papers_pca[name]
        active = [hoap2.hand_names.index(h) for h in task.scene["active_hands"]]
        ratios = constraint_ratios(skill, hoap2, active)
        assert ratios["hand_object_at_grasp"] < 0.5, (name, ratios)  # relative constraint at the grasp
        if name != "chess":  # bucket and sugar end at an absolute position
            assert ratios["hand_at_end"] < 0.2, (name, ratios)


def test_table2_dimensions(papers_pca):
    """With the paper's PCA rule the dimensions fall in the range of the paper's Table II."""
    for name, skill in papers_pca.items():
        for variable, n, T, d, D, K in skill.table()[:3]:
            bic = skill.models[variable].bic_scores
            assert 2 <= D <= 5, (name, variable, D)
            # a motion over time is not one Gaussian: BIC prefers K ≥ 2, and K is its minimiser
            assert K >= 2 and K == min(bic, key=bic.get) and bic[K] < bic[1], (name, variable, K)


@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_a_far_object_stays_put_and_is_reported(skills, hoap2):
    """An object 1.7 m away (4.8 × the arm's reach) is reproduced towards, said unreachable and left
    where it is; one 17 m away (48 ×) is refused as millimetres typed for metres."""
    task, skill = skills["chess"]
    o = grasp_points(task.scene, [1.0, 1.0, 1.0], hoap2)
    with pytest.warns(UserWarning, match=r"unreachable object: .*1\.7\d\d m .* reach of 0\.359 m"):
        rep = reproduce(skill, hoap2, o)
    res = outcome(rep, task.scene, hoap2)
    assert res["reachable"] is False and res["object_moved"] == {"r_hand": False} and not res["grasp_reached"]
    np.testing.assert_array_equal(res["object_final"]["r_hand"], [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"4\d× its reach of 0\.359 m: positions are in metres"):
        reproduce(skill, hoap2, grasp_points(task.scene, [10.0, 10.0, 10.0], hoap2))


def test_limits_ok_covers_the_velocity_limits(skills, hoap2):
    """`limits ok` (limits_respected) checks the URDF's speeds too: the paper's unconstrained
    controller (latent space, limits=False) joining a start 0.3 rad away breaks them and says no; with the
    limits the same start says yes."""
    import warnings

    task, skill = skills["chess"]
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    start = hoap2.clip(skill.demos.theta[0, 0] + 0.3 * (-1.0) ** np.arange(hoap2.n_joints))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the start lies outside the demonstrated ones: said
        free = reproduce(skill, hoap2, o, theta0=start, space="latent", limits=False, solver="analytic")
        kept = reproduce(skill, hoap2, o, theta0=start)
    speed = np.abs(np.diff(free.theta, axis=0)) / np.diff(free.t)[:, None]
    assert (speed > hoap2.max_velocity).any()  # the free join is faster than the URDF allows
    assert np.all((free.theta >= hoap2.lower) & (free.theta <= hoap2.upper))  # positions alone would say yes
    assert outcome(free, task.scene, hoap2)["limits_respected"] is False
    assert outcome(kept, task.scene, hoap2)["limits_respected"] is True


def test_shipped_positions_are_reachable_without_warning(skills, hoap2):
    import warnings

    for name, (task, skill) in skills.items():
        for p in task.scene["test"]["positions"]:
            with warnings.catch_warnings():
                warnings.simplefilter("error", UserWarning)
                warnings.simplefilter("ignore", ExtrapolationWarning)  # some test positions lie outside the demonstrations: said
                rep = reproduce(skill, hoap2, grasp_points(task.scene, p, hoap2))
            res = outcome(rep, task.scene, hoap2)
            assert res["reachable"], (name, p)
            tol = task.scene["goal"].get("tolerance", 0.01)  # a hand that never closed (the skill waited for it) moves nothing
            assert all(res["object_moved"][h] == (res["grasp_distance"][h] is not None and res["grasp_distance"][h] <= tol)
                       for h in res["object_moved"]), (name, p, res)


def test_reach_bounds_every_posture(hoap2, rng):
    base, reach = hoap2.reach()
    x = hoap2.hands(rng.uniform(hoap2.lower, hoap2.upper, (5000, hoap2.n_joints)))
    for h in range(hoap2.n_hands):
        d = np.linalg.norm(x[:, 3 * h: 3 * h + 3] - base[h], axis=1)
        assert d.max() <= reach[h] and d.max() > 0.95 * reach[h]  # a bound, and not a loose one


def test_an_unreachable_keyframe_is_refused(hoap2):
    import copy

    scene = copy.deepcopy(load("chess").scene)
    first = next(kf for kf in scene["keyframes"] if kf["hand"] == "r_hand")
    first["position"] = [0.8, 0.0, 0.0]
    with pytest.raises(ValueError, match=rf"keyframe at time {first['time']:g} of hand 'r_hand' cannot be reached: .* mm from it"):
        teach(scene, hoap2, n=1)

"""The generated distribution of scenes (pbdqp.scenes.generator): seeded, valid, as wide as asked,
and a few fixed seeds reproduced by the default controller (the benchmark, benchmarks/generalisation.py,
runs many)."""

import warnings

import numpy as np
import pytest

import pbdqp
from pbdqp.scenes import grasp_points, outcome
from pbdqp.scenes.folders import scene_frames, task_parameterized
from pbdqp.scenes.generator import KINDS, ROBOTS, draw_positions, far_start, generate, succeeded, teach_scene
from learned import learn_once

pytest.importorskip("cmeel", reason="example-robot-data is not installed (pip install \"pbdqp[robots]\")")


def test_a_seed_draws_one_valid_scene_and_the_seeds_cover_the_distribution():
    """The same seed gives the same scene; 40 seeds give every robot and every kind, held
    orientations and task frames, posture spreads within [0.05, 0.5] rad inside the joint limits, 5–12
    demonstrations; every scene passes the scene file's own checks."""
    drawn = [generate(seed) for seed in range(40)]
    assert generate(7).scene == drawn[7].scene and generate(8).scene != drawn[7].scene
    assert {g.robot_kind for g in drawn} == set(ROBOTS)
    assert {g.kind for g in drawn} == set(KINDS)
    assert any(g.orientation for g in drawn) and any(task_parameterized(g.scene) for g in drawn)
    for g in drawn:
        scene_frames(g.scene)  # the frames and keyframes' frames check of a scene file
        assert 0.05 <= g.posture_spread <= 0.5 and 5 <= g.scene["n_demos"] <= 12
        robot = g.robot()
        for name, (lo, hi) in g.scene["teacher"]["posture"].items():
            i = robot.joint_names.index(name)
            assert robot.lower[i] - 1e-9 <= lo <= hi <= robot.upper[i] + 1e-9 and hi - lo <= g.posture_spread + 1e-4  # rounded
        hands = {kf["hand"] for kf in g.scene["keyframes"]}
        assert hands == set(g.scene["active_hands"]) and (len(hands) == 2) == (g.kind == "lift")
    with pytest.raises(ValueError, match="needs two arms"):
        generate(0, robot="panda", kind="lift")
    with pytest.raises(ValueError, match="unknown robot 'pr2'"):
        generate(0, robot="pr2")


def test_a_far_start_is_the_distance_away_in_every_joint_within_the_limits():
    robot = generate(0, robot="baxter").robot()
    theta = np.clip(robot.rest, robot.lower + 0.1, robot.upper - 0.1)
    start = far_start(robot, theta)
    assert np.allclose(np.abs(start - theta), 0.3)
    assert np.all(start >= robot.lower + 0.05) and np.all(start <= robot.upper - 0.05)


@pytest.fixture(scope="module")
def baxter_lift():
    """A generated two-handed Baxter lift (seed 1001): the teacher varies every joint of both arms."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen, robot, demos = teach_scene(1001, robot="baxter")
    assert gen.kind == "lift"
    return gen, robot, learn_once(demos)


def test_the_default_controller_does_a_generated_lift_inside_and_from_a_far_start(baxter_lift):
    """At inside positions and from starts 0.3 rad away in every joint, both hands close within 1 cm
    of the handles and put the box within 1 cm of its goal, in about the skill's duration; from the
    far start the posture's part off the demonstrated subspace is taken back before the grasp
    (the controller that only damped those directions closed 3–12 mm off inside here, and from the
    far start waited 3 × the duration at 60–90 mm)."""
    gen, robot, skill = baxter_lift
    rng = np.random.default_rng(3)
    positions = draw_positions(gen, rng, 4)
    mean, A = skill.models["theta"].pca.mean, skill.models["theta"].pca.A
    for k, (p, _) in enumerate(positions):
        o = grasp_points(gen.scene, p, robot)
        learned_start = pbdqp.reproduce(skill, robot, o, limits=False, phase=False).theta[0]
        for theta0 in (None, far_start(robot, learned_start)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rep = pbdqp.reproduce(skill, robot, o, theta0=theta0)
            assert succeeded(outcome(rep, gen.scene, robot), gen.scene), (k, theta0 is not None, rep.missed)
            assert rep.t[-1] - rep.t[0] <= 1.2 * (skill.t[-1] - skill.t[0])
            if theta0 is not None:  # the start's part off the demonstrated subspace is taken back (PCA's own basis)
                off = (rep.theta - mean) - (rep.theta - mean) @ A @ A.T
                grasp = int(np.argmax(rep.h[:, 0] > 0.5))
                assert np.linalg.norm(off[grasp]) < 0.1 * np.linalg.norm(off[0])


def test_outside_positions_lie_beyond_the_spread(baxter_lift):
    gen, _, _ = baxter_lift
    centre, spread = np.array(gen.scene["object"]["position"]), np.array(gen.scene["object"]["spread"])
    for p, _ in draw_positions(gen, np.random.default_rng(0), 20, "outside"):
        assert np.any(np.abs(p - centre)[:2] > spread[:2])
    with pytest.raises(ValueError, match="'inside' or 'outside'"):
        draw_positions(gen, np.random.default_rng(0), 1, "beyond")

"""A held object is part of the robot while its hand holds it (pbdqp.geometry.held, Collisions(held=)):
measured with coal on the object's own shape carried rigidly in the hand's frame, independently of
the fitted balls the rows use."""

import coal
import numpy as np
import pinocchio as pin
import pytest

from pbdqp import reproduce
from pbdqp.geometry import HeldObject, grasp_window
from pbdqp.kinematics.collision import distance
from pbdqp.qp import Collisions, task_state
from pbdqp.scenes import grasp_points
from pbdqp.scenes.runs import run_contexts
from learned import learned

MARGIN = 0.01


@pytest.fixture(scope="module")
def wall():
    task, skill = learned("panda_wall")
    window = grasp_window(skill.hand_commands(), 0)
    cube = HeldObject("box", [0.06] * 3, "panda_hand_tcp", window=window)  # a 6 cm cube, its centre at the grasp point
    o = np.array(task.scene["test"]["positions"][0], float)
    return task, skill, cube, o


def carried_clearance(robot, rep, cube, obstacles) -> float:
    """The cube's least coal distance to the obstacles over the steps it is held: its own box, at the
    hand's pose (pinocchio) times its placement in the hand's frame."""
    frame = robot.frame_id(cube.hand)
    steps = np.rint(rep.phase).astype(int)
    worst = np.inf
    for theta, k in zip(rep.theta, steps):
        if not cube.held_at(k):
            continue
        T = robot.frame_kinematics(theta, [frame], jacobian=False)[0][0] * pin.SE3(cube.placement())
        box = (coal.Box(*cube.size), coal.Transform3s(T.rotation, T.translation))
        worst = min(worst, min(distance(box, ob.coal())[0] for ob in obstacles))
    return worst


@pytest.mark.filterwarnings("ignore::pbdqp.errors.DivergenceWarning")  # over the wall with the cube: a long way round
def test_without_the_attachment_the_cube_passes_through_the_wall_and_with_it_keeps_the_margin(wall):
    """Teeth: the arm keeps its margin from panda_wall's wall while the 6 cm cube it carries cuts
    through the wall (coal, the cube's box: clearance < 0); with the cube attached the same task is
    done (every agreed moment met) and arm and cube keep the margin less 1 mm; the compiled rollout
    is the Python step's."""
    task, skill, cube, position = wall
    robot = task.robot
    o = grasp_points(task.scene, position, robot)
    plain = reproduce(skill, robot, o, constraints=[Collisions(robot, task.obstacles, margin=MARGIN)])
    arm = Collisions(robot, task.obstacles, margin=MARGIN)
    assert plain.reached and arm.clearances(plain.theta, geometry="meshes").min() >= MARGIN - 1e-3
    assert carried_clearance(robot, plain, cube, task.obstacles) < 0.0  # through the wall

    attached = Collisions(robot, task.obstacles, margin=MARGIN, held=cube)
    rep = reproduce(skill, robot, o, constraints=[attached])
    assert rep.stats["engine"] == "numba" and rep.reached
    assert arm.clearances(rep.theta, geometry="meshes").min() >= MARGIN - 1e-3
    assert carried_clearance(robot, rep, cube, task.obstacles) >= MARGIN - 1e-3
    slow = reproduce(skill, robot, o, constraints=[attached], engine="python", solver="active_set")
    assert len(slow.theta) == len(rep.theta)
    np.testing.assert_allclose(slow.theta, rep.theta, atol=1e-9)


@pytest.mark.filterwarnings("ignore::pbdqp.errors.DivergenceWarning")
def test_the_held_objects_rows_join_only_while_it_is_held(wall):
    """At a posture beside the wall, the held cube's rows are among the step's rows at a skill step
    inside its window and not outside it; its fitted balls contain its box (every corner and
    face centre of the box, placed by pinocchio, lies in a ball)."""
    task, skill, cube, position = wall
    robot = task.robot
    attached = Collisions(robot, task.obstacles, margin=MARGIN, held=cube)
    first, stop = cube.window
    plain = reproduce(skill, robot, grasp_points(task.scene, position, robot), constraints=[attached])
    near = plain.theta[int(np.argmin(attached.held_clearances(plain.theta, "spheres").min(axis=1)))]
    counts = {}
    for step in (first - 1, first, stop - 1, stop):
        state = task_state(robot, near, 0.04)
        state.phase = float(step)
        G, h = attached.inequalities(state) or (np.zeros((0, robot.n_joints)), np.zeros(0))
        counts[step] = len(h)
    assert counts[first] == counts[stop - 1] > counts[first - 1] == counts[stop]
    assert len(attached.rows(near, held=True)[1]) == counts[first] and len(attached.rows(near)[1]) == counts[stop]

    model = attached.model
    R, p, _ = robot.joint_frames(near)
    centres = model.ball_centres(R, p)[model.body_start[-2]:model.body_start[-1]]
    radii = model.bodies[-1].radii
    T = robot.frame_kinematics(near, [robot.frame_id(cube.hand)], jacobian=False)[0][0]
    half = cube.size / 2
    local = [s * half for s in np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).reshape(3, -1).T
             if np.abs(s).max() == 1]  # the box's surface points: corners, edge and face centres
    for point in local:
        world = T.act(point + cube.offset)
        assert np.min(np.linalg.norm(centres - world, axis=1) - radii) <= 1e-9


def test_a_scene_object_with_a_shape_is_held_in_the_runs(wall):
    """A scene whose [object] has a shape and a size: the run's Collisions carries it over the
    skill's grasp window and its results say the held object's clearance (coal, its box)."""
    task, skill, cube, position = wall
    scene = dict(task.scene, object=dict(task.scene["object"], shape="box", size=[0.06] * 3))
    shaped = type("Task", (), {"scene": scene, "obstacles": task.obstacles, "robot": task.robot})()
    results, reps = run_contexts(skill, task.robot, shaped, [(position, {})], detour=False)
    assert results[0]["held_clearance"] >= MARGIN - 1e-3 and results[0]["held_clearance_pair"] == "held box – wall"
    assert abs(results[0]["held_clearance"] - carried_clearance(task.robot, reps[0], cube, task.obstacles)) < 1e-9
    assert HeldObject.from_scene(task.scene) is None  # no shape: only the arm
    assert "put_down_clearance" not in results[0]
    # rests = true: reproduced once more clear of the cube where it was put down, the same motion up to the release
    resting = dict(scene, object=dict(scene["object"], rests=True))
    rested = type("Task", (), {"scene": resting, "obstacles": task.obstacles, "robot": task.robot})()
    again, reps_again = run_contexts(skill, task.robot, rested, [(position, {})], detour=False)
    release = int(np.flatnonzero(np.rint(reps[0].phase) >= cube.window[1])[0])
    np.testing.assert_array_equal(reps_again[0].theta[:release], reps[0].theta[:release])
    assert again[0]["put_down_clearance"] >= MARGIN - 1e-3
    with pytest.raises(ValueError, match="rests is true or false"):
        HeldObject.from_scene(dict(resting, object=dict(resting["object"], rests="yes")))


def test_grasp_windows_by_hand():
    commands = np.array([[0, 1], [0, 1], [1, 1], [1, 0], [1, 0], [0, 0], [0, 1]])
    assert grasp_window(commands, 0) == (2, 5)
    assert grasp_window(commands, 1) == (0, 3)  # closed from the start
    assert grasp_window(np.zeros((4, 1)), 0) is None
    assert grasp_window(np.array([[0], [1], [1]]), 0) == (1, 3)  # never opens: to the end
    cube = HeldObject("box", [0.04] * 3, "h", window=(2, 5))
    np.testing.assert_array_equal(cube.held_along([1.4, 1.6, 4.4, 4.6]), [False, True, True, False])  # phases rounded
    assert cube.held_at(2) and not cube.held_at(5) and HeldObject("sphere", [0.02], "h").held_along([0.0, 9.0]).all()


def test_held_object_mistakes_are_named(wall, hoap2):
    task = wall[0]
    with pytest.raises(ValueError, match="shape is one of box, cylinder, sphere"):
        HeldObject("cone", [0.1], "panda_hand_tcp")
    with pytest.raises(ValueError, match=r"a held cylinder's size is \(radius, height\)"):
        HeldObject("cylinder", [0.1], "panda_hand_tcp")
    with pytest.raises(ValueError, match="positive metres"):
        HeldObject("sphere", [-0.1], "panda_hand_tcp")
    with pytest.raises(ValueError, match=r"offset is its centre \(3,\)"):
        HeldObject("sphere", [0.1], "panda_hand_tcp", offset=[0, 0])
    with pytest.raises(ValueError, match="window is"):
        HeldObject("sphere", [0.1], "panda_hand_tcp", window=(5, 5))
    with pytest.raises(ValueError, match="not one of the robot's hands"):
        Collisions(task.robot, task.obstacles, held=HeldObject("sphere", [0.02], "r_hand"))
    with pytest.raises(ValueError, match="give some"):
        Collisions(hoap2, [], self_collision=True, held=HeldObject("sphere", [0.02], "r_hand"))
    with pytest.raises(ValueError, match="has a shape .* but no size"):
        HeldObject.from_scene({"name": "s", "object": {"shape": "box"}, "active_hands": ["h"]})
    assert HeldObject.from_scene({"object": {"shape": "sphere", "size": 0.03}, "robot": {"hands": ["h"]}}).hand == "h"


@pytest.mark.filterwarnings("ignore::pbdqp.errors.DivergenceWarning")  # held back at the wall, then diverging
def test_a_reproduction_blocked_by_the_held_object_says_so(wall):
    """A 12 cm cube cannot pass over panda_wall's wall within the margin where the arm alone could:
    the reproduction is blocked, by the held object's pair, held at the margin."""
    task, skill, _, position = wall
    robot = task.robot
    big = HeldObject("box", [0.12] * 3, "panda_hand_tcp", window=grasp_window(skill.hand_commands(), 0))
    rep = reproduce(skill, robot, grasp_points(task.scene, position, robot),
                    constraints=[Collisions(robot, task.obstacles, margin=MARGIN, held=big)])
    assert not rep.reached and rep.blocked["pair"] == "held box – wall"
    assert MARGIN <= rep.blocked["clearance"] <= MARGIN + 0.003 and "held box – wall held at" in rep.missed



def test_an_obstacle_over_the_put_down_spot_is_said_blocked_never_reached(wall):
    """The distribution's impassable counterpart (placements.over_put_down): an obstacle drawn over
    the put-down end is kept only where the cube, put down, is within the margin of it (checked
    here with coal on the cube's own box at the release posture); the reproduction with it says
    what blocked it and is not reached."""
    from pbdqp.scenes.placements import PUT_DOWN, over_put_down

    task, skill, cube, position = wall
    robot = task.robot
    o = grasp_points(task.scene, position, robot)
    free = [reproduce(skill, robot, o)]
    placement, shut = over_put_down(skill, robot, task.scene, cube, free, np.random.default_rng(3), MARGIN)
    assert PUT_DOWN[0] <= placement.fraction <= PUT_DOWN[1]
    release = free[0].theta[cube.window[1] - 1]
    frame = robot.frame_id(cube.hand)
    T = robot.frame_kinematics(release, [frame], jacobian=False)[0][0] * pin.SE3(cube.placement())
    box = (coal.Box(*cube.size), coal.Transform3s(T.rotation, T.translation))
    assert distance(box, placement.obstacle.coal())[0] < MARGIN
    rep = reproduce(skill, robot, o, constraints=[shut])
    assert not rep.reached and (rep.blocked is not None or rep.missed is not None)


@pytest.mark.filterwarnings("ignore::pbdqp.errors.DivergenceWarning")
def test_an_object_put_down_is_kept_clear_after_its_release_only(wall):
    """Collisions.put_down: the object's solid where the hand let go of it (pinocchio: the cube's box
    at the last held posture) joins the rows from the window's stop on, against the arm but the
    hand that held it. Teeth: let go of halfway along the transport, with a 1 cm ball left where
    panda_link5 passes 12 steps later, the free motion cuts into the ball (coal, < 0) while with
    it the arm keeps the margin less 1 mm; the motion up to the release is the same bit for bit,
    and the compiled rollout is the Python step's."""
    from pbdqp.geometry import Box, Sphere

    task, skill, cube, position = wall
    robot = task.robot
    o = grasp_points(task.scene, position, robot)
    attached = Collisions(robot, task.obstacles, margin=MARGIN, held=cube)
    rep = reproduce(skill, robot, o, constraints=[attached])
    put = attached.put_down(rep)
    last = int(np.flatnonzero(cube.held_along(rep.phase))[-1])
    T = robot.frame_kinematics(rep.theta[last], [robot.frame_id(cube.hand)], jacobian=False)[0][0] * pin.SE3(cube.placement())
    rest = put.put_down_obstacle
    assert isinstance(rest, Box) and np.allclose(rest.position, T.translation) and np.allclose(rest.rotation, T.rotation)
    hand = {b.link for i, b in enumerate(put.model.bodies) if i in put.moving and (i, len(task.obstacles)) not in put.put_down_pairs}
    assert "panda_hand" in hand and "panda_link1" not in hand

    first, stop = cube.window
    early = cube.during((first, (first + stop) // 2))  # let go of halfway
    held = Collisions(robot, task.obstacles, margin=MARGIN, held=early)
    free = reproduce(skill, robot, o, constraints=[held])
    release = int(np.flatnonzero(np.rint(free.phase) >= early.window[1])[0])
    link5 = robot.frame_kinematics(free.theta[release + 12], [robot.frame_id("panda_link5")], jacobian=False)[0][0].translation
    ball = Sphere(link5, 0.01, name="left there")
    left = Collisions(robot, task.obstacles, margin=MARGIN, held=early, put_down=ball)
    assert left.put_down_clearances(free.theta[release:]).min() < 0.0  # the free motion goes through it
    rep = reproduce(skill, robot, o, constraints=[left])
    np.testing.assert_array_equal(rep.theta[:release], free.theta[:release])
    after = np.rint(rep.phase) >= early.window[1]
    assert rep.reached and left.put_down_clearances(rep.theta[after]).min() >= MARGIN - 1e-3
    slow = reproduce(skill, robot, o, constraints=[left], engine="python", solver="active_set")
    assert len(slow.theta) == len(rep.theta)
    np.testing.assert_allclose(slow.theta, rep.theta, atol=1e-9)
    with pytest.raises(ValueError, match="put_down is an obstacle"):
        Collisions(robot, task.obstacles, put_down=ball)

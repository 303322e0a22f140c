"""Task frames in the data: poses checked, hands seen from a frame (hand-worked), demonstrations
that carry frames, and the paper's model kept for demonstrations whose frames add nothing."""

import numpy as np
import pytest

from pbdqp import DemoSet, Skill, learn, reproduce
from pbdqp.learning.frames import check_transforms, hand_views, rotate_hands, yaw_of, yaw_transform
from pbdqp.scenes import grasp_points, load

from learned import learn_once


def test_a_hand_seen_from_a_turned_frame_hand_worked():
    T = yaw_transform([1.0, 2.0, 0.5], np.pi / 2)  # x of the frame points along world y
    np.testing.assert_allclose(T[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    assert yaw_of(T) == pytest.approx(np.pi / 2)
    # a hand 1 m along world y from the origin is 1 m along the frame's own x; one 1 m along world
    # −x is 1 m along the frame's y
    view = hand_views(np.array([1.0, 3.0, 0.5, 0.0, 2.0, 0.5]), np.array([1.0, 2.0, 0.5] * 2), T[:3, :3])
    np.testing.assert_allclose(view, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(rotate_hands(T[:3, :3], view), [0.0, 1.0, 0.0, -1.0, 0.0, 0.0], atol=1e-15)


def test_bad_poses_are_refused():
    with pytest.raises(ValueError, match="4, 4"):
        check_transforms("frames['goal']", np.eye(3))
    bad_row = np.eye(4)
    bad_row[3, 0] = 1.0
    with pytest.raises(ValueError, match="last row"):
        check_transforms("frames['goal']", bad_row)
    mirror = np.diag([1.0, -1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="rotation"):
        check_transforms("frames['goal']", mirror)
    with pytest.raises(ValueError, match="NaN|finite"):
        check_transforms("frames['goal']", np.full((4, 4), np.nan))


@pytest.fixture(scope="module")
def turned():
    return load("chess_turned")


def test_demonstrations_keep_their_frames_and_see_the_hands_from_them(turned, tmp_path):
    demos = turned.demos
    assert demos.task_parameterized and demos.frame_names == ["object"]
    T = demos.frames["object"]
    assert np.ptp([yaw_of(t) for t in T]) > 0.5  # the piece turned between demonstrations
    views = demos.frame_views()["y"]
    k, j = 3, 40
    R, o = T[k, :3, :3], demos.objects[k, :3]
    np.testing.assert_allclose(views[k, j, :3], R.T @ (demos.x[k, j, :3] - o), atol=1e-12)
    np.testing.assert_allclose(demos.object_offsets(), 0.0, atol=1e-12)  # chess: the grasp point is the piece
    path = demos.save(tmp_path / "turned.npz")
    again = DemoSet.load(path)
    np.testing.assert_array_equal(again.frames["object"], T)
    assert "frames=['object']" in repr(again)


def test_object_points_must_move_with_the_object_frame(turned):
    demos = turned.demos
    shifted = demos.objects.copy()
    shifted[2, :3] += 0.01  # one demonstration's point 1 cm off its frame
    with pytest.raises(ValueError, match="do not turn and move with frames"):
        demos.replace(objects=shifted)
    with pytest.raises(ValueError, match="16, 4, 4"):
        demos.replace(frames={"object": demos.frames["object"][:3]})


def test_frames_that_add_nothing_keep_the_papers_model(hoap2):
    """Demonstrations whose object frame only translates: the paper's skill, with results equal to
    the same demonstrations without frames."""
    task = load("chess")
    demos = task.demos
    poses = np.tile(np.eye(4), (demos.n, 1, 1))
    poses[:, :3, 3] = demos.objects[:, :3]
    framed = demos.replace(frames={"object": poses})
    assert not framed.task_parameterized
    a, b = learn(demos), learn(framed)
    assert a.frames is None and b.frames is None
    o = grasp_points(task.scene, task.scene["object"]["position"], hoap2)
    np.testing.assert_array_equal(reproduce(a, hoap2, o).theta, reproduce(b, hoap2, o).theta)


def test_a_task_parameterized_skill_round_trips(turned, tmp_path):
    skill = learn_once(turned.demos)  # the skill the task frames' tests learn from these demonstrations
    assert skill.frames == ["object"] and skill.frame_models == ["y"]
    path = skill.save(tmp_path / "skill.npz")
    again = Skill.load(path)
    assert again.frames == ["object"]
    np.testing.assert_array_equal(again.demos.frames["object"], turned.demos.frames["object"])
    np.testing.assert_allclose(again.reference("y").mean, skill.reference("y").mean)

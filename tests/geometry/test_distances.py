"""The compiled ball-to-obstacle distances against coal, and the balls fitted to the collision
meshes against the meshes (they contain them: never more clearance than coal reports)."""

import coal
import numpy as np
import pytest

from pbdqp.geometry import Box, Capsule, Plane, Sphere, obstacle, obstacles_from_scene
from pbdqp.geometry.distance import ball_to_obstacle
from pbdqp.kinematics.collision import distance
from pbdqp.scenes import load

OBSTACLES = [Box([0.5, 0.1, 0.3], [0.3, 0.1, 0.4], yaw=0.7), Sphere([0.2, -0.3, 0.5], 0.12),
             Capsule([0.1, 0.2, 0.1], [0.4, -0.1, 0.6], 0.05), Plane([0.0, 0.0, 0.1], [0.2, -0.1, 1.0])]


@pytest.mark.parametrize("ob", OBSTACLES, ids=lambda o: o.shape)
def test_ball_distance_equals_coal(ob, rng):
    """d from the closed form = coal's signed distance (outside and inside), and n is ∂d/∂c
    (central differences of the closed form)."""
    n = np.empty(3)
    inside = 0
    for _ in range(200):
        c, r = rng.uniform(-0.2, 0.9, 3), rng.uniform(0.01, 0.1)
        d = ball_to_obstacle(c[0], c[1], c[2], r, ob.kind, ob.params, n)
        reference = distance((coal.Sphere(r), coal.Transform3s(np.eye(3), c)), ob.coal())[0]
        assert d == pytest.approx(reference, abs=1e-9)
        inside += d < -r
        grad = np.empty(3)
        for a in range(3):
            e = np.zeros(3)
            e[a] = 1e-6
            grad[a] = (ball_to_obstacle(*(c + e), r, ob.kind, ob.params, np.empty(3)) -
                       ball_to_obstacle(*(c - e), r, ob.kind, ob.params, np.empty(3))) / 2e-6
        assert np.allclose(grad, n, atol=1e-5)
    if ob.shape in ("box", "plane"):
        assert inside > 0  # the centre inside the solid was tried too


def test_fitted_balls_contain_the_panda_meshes(rng):
    """Every corner of every collision shape lies in one of its balls, and against a box at random
    postures the balls never report more clearance than coal on the meshes."""
    from pbdqp.qp import Collisions
    robot = load("panda_cube").robot
    model = robot.collision
    for i, body in enumerate(model.bodies):
        M = body.placement
        if isinstance(body.shape, coal.BVHModelBase):
            corners = np.array(body.shape.vertices())
        elif isinstance(body.shape, coal.Box):
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * body.shape.halfSide
        else:
            continue
        corners = corners @ M[:3, :3].T + M[:3, 3]
        gap = np.sqrt(((corners[:, None] - body.centres[None]) ** 2).sum(axis=2)) - body.radii[None]
        assert (gap.min(axis=1) <= 1e-12).all(), body.name
    col = Collisions(robot, [Box([0.45, 0.0, 0.3], [0.2, 0.2, 0.2])], margin=0.0)
    thetas = rng.uniform(robot.lower, robot.upper, (15, robot.n_joints))
    spheres, meshes = col.clearances(thetas), col.clearances(thetas, geometry="meshes")
    assert (spheres <= meshes + 1e-9).all()
    assert (meshes < 0).any() and (meshes > 0).any()  # postures in and out of the box


def test_obstacle_entries_are_checked():
    ob = obstacle({"shape": "box", "position": [0, 0, 0], "size": [1, 2, 3], "yaw": 0.5})
    assert ob.to_dict()["size"] == [1.0, 2.0, 3.0]
    assert obstacle(ob.to_dict()).to_dict() == ob.to_dict()
    with pytest.raises(ValueError, match="unknown key.*sise"):
        obstacle({"shape": "box", "position": [0, 0, 0], "size": [1, 1, 1], "sise": 2})
    with pytest.raises(ValueError, match="shape must be one of"):
        obstacle({"shape": "cone", "position": [0, 0, 0]})
    with pytest.raises(ValueError, match="needs radius"):
        obstacle({"shape": "sphere", "position": [0, 0, 0]})
    with pytest.raises(ValueError, match="positive"):
        obstacle({"shape": "sphere", "position": [0, 0, 0], "radius": -1})
    with pytest.raises(ValueError, match="obstacle 2"):
        obstacles_from_scene({"name": "s", "obstacles": [{"shape": "plane", "position": [0, 0, 0]}, {"shape": "box"}]})
    wall = load("panda_wall").obstacles
    assert [o.name for o in wall] == ["wall"] and wall[0].size.tolist() == [0.4, 0.02, 0.14]
    assert load("panda_cube").obstacles == []


def test_a_surface_fitted_again_gets_the_same_balls_and_a_moved_one_moved_balls():
    """fit keeps what it fitted in the process (a robot built again, e.g. by the next `pbdqp run`,
    fits its meshes once): the same mesh and placement give the same balls as a fit from scratch,
    returned as new arrays; the mesh placed 10 cm further gets its balls 10 cm further, and a
    changed spacing is fitted anew."""
    from pbdqp.geometry import spheres

    body = next(b for b in load("panda_cube").robot.collision.bodies if isinstance(b.shape, coal.BVHModelBase))
    spheres._FITTED.clear()
    fresh = spheres.fit(body.shape, body.placement)
    again = spheres.fit(body.shape, body.placement)
    np.testing.assert_array_equal(again[0], fresh[0])
    np.testing.assert_array_equal(again[1], fresh[1])
    again[0][:] = 0.0  # the caller's arrays: the record is not theirs
    np.testing.assert_array_equal(spheres.fit(body.shape, body.placement)[0], fresh[0])
    moved = body.placement.copy()
    moved[:3, 3] += [0.1, 0.0, 0.0]
    shifted = spheres.fit(body.shape, moved)
    np.testing.assert_allclose(shifted[0], fresh[0] + [0.1, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(shifted[1], fresh[1], atol=1e-12)
    coarse = spheres.fit(body.shape, body.placement, spacing=1.0)
    assert len(coarse[1]) == 1 < len(fresh[1])


def test_the_k_means_steps_of_a_fit_equal_their_brute_force_forms(rng):
    """spheres.nearest and spheres.cluster_boxes (the fit's k-means: the nearest centre of each
    triangle, each cluster's bounding-box centre from its triangles' boxes) give exactly what the
    forms written out here give: argmin over the (N, k, 3) squared differences summed, and
    box_centre of every corner of a cluster's triangles, a cluster without a member kept where it
    was; with ties (points on a grid, centres at equal distances) and an empty cluster."""
    from pbdqp.geometry import spheres

    T = np.round(rng.uniform(-1, 1, (300, 3, 3)), 1)  # a 0.1 grid: many equal distances
    mid = T.mean(axis=1)
    centres = np.array([[0.0, 0, 0], [0.5, 0, 0], [-0.5, 0, 0], [0.25, 0, 0], [9.0, 9, 9]])  # the last is nobody's
    label = spheres.nearest(mid, centres)
    np.testing.assert_array_equal(label, np.argmin(((mid[:, None, :] - centres[None]) ** 2).sum(axis=2), axis=1))
    assert 4 not in label
    boxes = spheres.cluster_boxes(T.min(axis=1), T.max(axis=1), label, centres)
    expected = np.array([spheres.box_centre(T[label == c].reshape(-1, 3)) if np.any(label == c) else centres[c]
                         for c in range(len(centres))])
    np.testing.assert_array_equal(boxes, expected)

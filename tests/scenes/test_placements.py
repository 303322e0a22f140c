"""Obstacles across a transport (pbdqp.scenes.placements), checked on hand-made paths: the obstacle
stands in the path's way where and as high as drawn, and the generator's transport length."""

import numpy as np
import pytest

from pbdqp.geometry.distance import ball_to_obstacle
from pbdqp.scenes import generator
from pbdqp.scenes.placements import KINDS, place, transport


def arc(k=60):
    """A transport that rises 8 cm then runs 30 cm along y and comes down 3 cm: (k, 3)."""
    s = np.linspace(0, 1, k)
    return np.column_stack([0.5 + 0.0 * s, -0.15 + 0.30 * s, 0.15 + 0.08 * np.sin(np.pi * s) + 0.0 * s])


@pytest.mark.parametrize("kind", KINDS)
def test_an_obstacle_stands_across_the_path_where_and_as_high_as_drawn(kind):
    path = arc()
    for seed in range(20):
        p = place(path, table=0.13, rng=np.random.default_rng(seed), kind=kind, seed=seed)
        box = p.obstacle
        assert 0.25 <= p.fraction <= 0.75 and 0.01 <= p.above <= 0.08
        inside = [ball_to_obstacle(*x, 0.0, box.kind, box.params, np.empty(3)) < 0 for x in path]
        assert any(inside), "the path goes through the obstacle"
        top = box.position[2] + box.size[2] / 2
        assert box.position[2] - box.size[2] / 2 == pytest.approx(0.13)  # on the table
        # the top is `above` over the path where it stands (the path point nearest the box's centre in the plane)
        k = int(np.argmin(np.linalg.norm(path[:, :2] - box.position[:2], axis=1)))
        assert top - path[k, 2] == pytest.approx(p.above, abs=0.01)
        across, along = box.size[1], box.size[0]
        if kind == "post":
            assert 0.04 <= across <= 0.08 and along == across
        else:
            assert 0.04 <= across <= 0.40 and (along == 0.02 if kind == "wall" else 0.06 <= along <= 0.12)
        # turned to face the path: its thin side along the travel (+y here)
        assert abs(abs(np.cos(box.yaw)) - 0.0) < 1e-6 or kind == "post"
    assert place(path, 0.13, np.random.default_rng(1)).kind in KINDS
    with pytest.raises(ValueError, match="kind must be one of"):
        place(path, 0.13, np.random.default_rng(1), kind="fence")
    with pytest.raises(ValueError, match="does not move"):
        place(np.zeros((5, 3)), 0.0, np.random.default_rng(1))


def test_the_transport_is_the_held_stretch_of_the_hand_path():
    hands = np.arange(24, dtype=float).reshape(8, 3)
    commands = np.array([[0], [0], [1], [1], [1], [0], [0], [0]])
    np.testing.assert_array_equal(transport(hands, commands), hands[2:5])
    with pytest.raises(ValueError, match="never closes"):
        transport(hands, np.zeros((8, 1)))


def test_the_generators_transport_length():
    """The Panda's place spot 6–11 cm from the object by default (its length scale 0.1 m), 25–40 cm
    with the obstacle distribution's longer transport."""
    for seed in range(6):
        for (low, high), transport_ in (((0.06, 0.11), generator.TRANSPORT), ((0.25, 0.40), (2.5, 4.0))):
            gen = generator.generate(seed, robot="panda", kind="pick_place", frames="none", transport=transport_)
            goal, obj = np.array(gen.scene["goal"]["position"]), np.array(gen.scene["object"]["position"])
            assert low - 1e-4 <= np.linalg.norm((goal - obj)[:2]) <= high + 1e-4

"""A reproduction held at an obstacle says so: `blocked` names the obstacle, the pair and when."""

import warnings

import numpy as np
import pytest

from pbdqp import reproduce
from pbdqp.control.blocking import SLACK
from pbdqp.geometry import Box
from pbdqp.qp import Collisions
from pbdqp.scenes.report import reached_cell
from transport import transport, wall


@pytest.fixture(scope="module")
def panda():
    """The Panda's cube task, its free reproduction at the centre, and a wall across its transport
    placed from that free motion (independently of the controller): a thin box, 40 cm wide, across
    the hand's travel halfway between the grasp and the release, its top 3 cm above the hand there."""
    task, skill, robot, o, free, moments = transport()
    return task, skill, robot, o, free, wall(0.5, 0.03, 0.4), moments


def test_a_wall_across_the_transport_blocks_and_says_so(panda):
    task, skill, robot, o, free, wall, (grasp, release) = panda
    assert free.reached and free.blocked is None
    walls = Collisions(robot, [wall])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the divergence it also shows
        rep = reproduce(skill, robot, o, constraints=[walls])
    assert not rep.reached and rep.blocked is not None
    b = rep.blocked
    assert b["obstacle"] == "wall" and b["pair"].endswith("– wall") and b["moment"] == "release"
    assert walls.margin <= b["clearance"] <= walls.margin + walls.allowance + SLACK  # held at its margin
    clear = walls.clearances(rep.theta).min(axis=1)  # coal, every posture: the margin kept throughout
    assert clear.min() >= walls.margin
    assert skill.t[grasp] < b["time"] < skill.t[release]  # the contact began during the transport
    assert clear[b["posture"]] <= walls.margin + 0.02 < clear[: max(b["posture"] - 5, 1)].min()
    assert "blocked by the obstacle 'wall' from" in rep.missed and "before the release" in rep.missed
    assert reached_cell({"reached": False, "blocked": b, "finished": rep.finished, "moments": rep.moments}) == "no (blocked)"


def test_a_miss_with_nothing_in_the_way_is_not_called_blocked(panda):
    """The same wall moved 1 m aside, and the object out of the arm's reach: the goal is missed,
    but no body came near the wall, so nothing blocked it; with the wall aside and the object
    where it was, the constraint is kept and the task met."""
    task, skill, robot, o, free, wall, _ = panda
    aside = Box(wall.position + [0.0, np.copysign(1.0, wall.position[1]), 0.0], wall.size, name="aside")
    kept = Collisions(robot, [aside])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # out of reach: said by its own warning
        far = reproduce(skill, robot, o + np.tile([0.0, 0.0, 0.6], len(o) // 3), constraints=[kept])
        near = reproduce(skill, robot, o, constraints=[kept])
    assert not far.reached and far.blocked is None and "blocked" not in far.missed
    assert near.reached and near.blocked is None


def test_a_batch_says_which_contexts_were_blocked(panda):
    """reproduce_batch judges each context as reproduce does: the wall across the transport blocks
    the centre context (the same obstacle, pair and moment as one reproduce() call); with the wall
    moved aside nothing is blocked."""
    from pbdqp import reproduce_batch

    task, skill, robot, o, free, wall, _ = panda
    walls = Collisions(robot, [wall])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        one = reproduce(skill, robot, o, constraints=[walls])
        batch = reproduce_batch(skill, robot, np.array([o, o]), constraints=[walls])
        aside = reproduce_batch(skill, robot, np.array([o]), constraints=[
            Collisions(robot, [Box(wall.position + [0.0, np.copysign(1.0, wall.position[1]), 0.0], wall.size, name="aside")])])
    assert len(batch.blocked) == 2 and not batch.reached.any()
    for b in batch.blocked:
        assert {k: b[k] for k in ("obstacle", "pair", "moment")} == {k: one.blocked[k] for k in ("obstacle", "pair", "moment")}
        assert b["posture"] == one.blocked["posture"] and b["clearance"] == pytest.approx(one.blocked["clearance"], abs=1e-9)
    assert aside.reached.all() and aside.blocked == [None]

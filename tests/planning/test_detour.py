"""A detour around what blocks the learned motion: planned by OMPL, refined under the learned cost.

The obstacles are placed across the Panda cube task's transport from its free reproduction
(tests/transport.py), independently of the controller: walls over which the arm must lift, short
ones it may pass over or beside, a tall short one it must pass beside, boxes on the hand's path.
"""

import warnings

import numpy as np
import pytest

from pbdqp import reproduce
from pbdqp.planning import detour
from pbdqp.planning.detour import along
from pbdqp.qp import Collisions
from transport import box_on_path, transport, wall

TOLERANCE = 0.01  # m: grasp and goal

#: (obstacle, what the greedy controller alone does: "blocked" or "reached")
PLACEMENTS = {
    "a long wall halfway, its top 3 cm over the hand": (lambda: wall(0.5, 0.03, 0.4), "blocked"),
    "a long wall halfway, 8 cm over the hand": (lambda: wall(0.5, 0.08, 0.4), "blocked"),
    "a short wall halfway, 3 cm over the hand": (lambda: wall(0.5, 0.03, 0.12), "blocked"),
    "a short tall wall near the grasp": (lambda: wall(0.4, 0.06, 0.16), "blocked"),
    "a 6 cm box on the path halfway": (lambda: box_on_path(0.5, 0.06), "blocked"),
    "a long wall early, 3 cm over the rising hand": (lambda: wall(0.35, 0.03, 0.4), "reached"),
    "an 8 cm box on the path early": (lambda: box_on_path(0.4, 0.08), "reached"),
}


def _errors(rep):
    """The grasp's and the release's errors (m) of a reproduction's moments."""
    return {m["kind"]: m["error"] for m in rep.moments if m["kind"] in ("grasp", "release")}


@pytest.mark.parametrize("name", list(PLACEMENTS))
def test_the_detour_goes_round_and_the_greedy_controller_says_blocked(name):
    make, greedy_does = PLACEMENTS[name]
    task, skill, robot, o, free, _ = transport()
    obstacle = make()
    walls = Collisions(robot, [obstacle])
    assert walls.clearances(free.theta).min() < walls.margin  # the learned motion comes within the margin
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the blocked greedy motion's divergence
        greedy = reproduce(skill, robot, o, constraints=[walls])
        rep = detour(skill, robot, o, [walls])
    # the greedy controller alone: either it gets past (and the detour is not used) or it says what blocked it
    if greedy_does == "reached":
        assert greedy.reached and greedy.blocked is None and rep.stats["detour"] is None
    else:
        assert not greedy.reached and greedy.blocked["obstacle"] == obstacle.name
        d = rep.stats["detour"]
        assert d["planned"] and d["planner"] == "RRTConnect" and d["stretches"], d.get("why")
        assert d["blocked"] == greedy.blocked
    assert rep.reached, rep.missed
    errors = _errors(rep)
    assert set(errors) == {"grasp", "release"} and max(errors.values()) <= TOLERANCE, errors
    clear = walls.clearances(rep.theta, geometry="meshes").min(axis=1)  # coal on the URDF's meshes, every posture
    assert clear.min() >= walls.margin, clear.min()


def test_the_refine_brings_the_planned_motion_back_towards_the_demonstrations():
    """The planned path alone (iterations=0) keeps clear; refined, the total H falls to less than
    half its plan's (measured: 0.05–0.3 of it in 10 runs of other seeds, mostly ~1e-3) and the
    margin still holds at every posture (the fitted balls). A plan is the seed's: the same seed
    plans the same path, another seed another."""
    task, skill, robot, o, free, _ = transport()
    walls = Collisions(robot, [wall(0.5, 0.08, 0.4)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        planned = detour(skill, robot, o, [walls], iterations=0)
        again, other = (detour(skill, robot, o, [walls], iterations=0, seed=seed) for seed in (0, 1))
        refined = detour(skill, robot, o, [walls])
    np.testing.assert_array_equal(again.theta, planned.theta)
    assert other.theta.shape != planned.theta.shape or not np.array_equal(other.theta, planned.theta)
    assert walls.clearances(planned.theta).min() >= walls.margin + walls.allowance  # the planner's BUFFER beyond
    assert planned.stats["H_total"] == planned.stats["H_start"]  # iterations=0: the plan itself
    assert refined.stats["H_total"] < 0.5 * refined.stats["H_start"]  # the plan it refined
    assert walls.clearances(refined.theta).min() >= walls.margin
    assert np.all(refined.H[1:] >= 0)


def test_a_goal_inside_the_margin_and_misuse_are_said():
    """A wall just before the place spot: the learned end posture itself is within the margin and
    no posture with its hand pose keeps clear, so no plan is made and the greedy reproduction is
    returned, blocked, with the reason; and the arguments are checked."""
    task, skill, robot, o, free, _ = transport()
    walls = Collisions(robot, [wall(0.65, 0.05, 0.4)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = detour(skill, robot, o, [walls])
    assert not rep.stats["detour"]["planned"] and rep.blocked is not None and not rep.reached
    assert "ends within the margin" in rep.stats["detour"]["why"]
    with pytest.raises(ValueError, match="Collisions"):
        detour(skill, robot, o, [])
    with pytest.raises(ValueError, match="unknown planner 'PRM'"):
        detour(skill, robot, o, [walls], planner="PRM")
    with pytest.raises(ValueError, match="plan_time"):
        detour(skill, robot, o, [walls], plan_time=0)
    with pytest.raises(ValueError, match="attempts"):
        detour(skill, robot, o, [walls], attempts=0)
    with pytest.raises(ValueError, match="pace"):
        detour(skill, robot, o, [walls], pace=-1.0)
    for seed in (-1, 1.5, True):
        with pytest.raises(ValueError, match="seed must be a whole number"):
            detour(skill, robot, o, [walls], seed=seed)


def test_postures_are_spread_along_the_path_by_its_length():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]])
    out = along(path, 5)  # length 4: a posture every unit
    assert np.allclose(out, [[0, 0], [1, 0], [1, 1], [1, 2], [1, 3]])
    assert np.allclose(along(np.zeros((3, 2)), 4), 0.0)


def test_a_replay_commands_the_reproduction_tick_by_tick():
    """Replay (the Controller's tick protocol for a computed motion): at one skill step per tick
    it commands the reproduction's postures one by one, and halfway between them at half a step."""
    from pbdqp.control.replay import Replay

    task, skill, robot, o, free, _ = transport()
    replay = Replay(free, skill, robot)
    assert np.array_equal(replay.reset(), free.theta[0])
    commands = [replay.step() for _ in range(skill.T - 1)]
    assert np.allclose(commands, free.theta[1:], atol=1e-12) and replay.done and replay.j == pytest.approx(free.phase[-1])
    replay.reset()
    half = replay.step(dt=0.5 * float(skill.t[1] - skill.t[0]))
    assert np.allclose(half, 0.5 * (free.theta[0] + free.theta[1]), atol=1e-12) and replay.j == pytest.approx(0.5 * free.phase[1])
    with pytest.raises(ValueError, match="dt must be"):
        replay.step(dt=0.0)


def test_a_replay_closes_the_gripper_only_where_its_command_puts_the_hand():
    """At the grasp (the hand's command changes) a replay fed a measured posture 2 cm off its
    command holds that command (at most MAX_WAIT), and goes on once the arm is there."""
    from pbdqp.control.replay import GATE, MAX_WAIT, Replay

    task, skill, robot, o, free, (grasp, _) = transport()
    replay = Replay(free, skill, robot)
    replay.reset()
    for k in range(1, grasp):
        assert np.allclose(replay.step(free.theta[k - 1]), free.theta[k])
    off = free.theta[grasp - 1] + 0.05  # the arm lags: its hand several cm from the command
    assert np.linalg.norm(robot.hands(off)[:3] - robot.hands(free.theta[grasp - 1])[:3]) > 4 * GATE
    held = [replay.step(off) for _ in range(3)]
    assert all(np.allclose(c, free.theta[grasp - 1]) for c in held) and replay.j < grasp - 0.5
    assert np.allclose(replay.step(free.theta[grasp - 1]), free.theta[grasp])  # the arm there: on it goes
    waits = Replay(free, skill, robot)
    waits.reset()
    for k in range(1, grasp):
        waits.step(free.theta[k - 1])
    ticks = 0
    while waits.j < grasp - 0.5:
        waits.step(off)
        ticks += 1
    assert ticks == int(np.ceil(MAX_WAIT / float(skill.t[1] - skill.t[0]) - 1e-9)) + 1  # it gave up waiting

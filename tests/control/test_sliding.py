"""Sliding along an obstacle (``Collisions(slide=True)``): the greedy controller goes round what
blocks the learned motion by itself where the obstacle is convex and a way round is near, keeps the
margin while it slides, and says ``blocked`` where there is none (a wall too tall and long to pass,
a U of three walls). The obstacles are placed across the Panda cube task's transport from its free
reproduction (tests/transport.py), independently of the controller. (At the 1 cm margin tested
here; how surely each is passed over nine margins of 8–12 mm — a motion in contact is sensitive —
is measured by benchmarks/sliding.py.)"""

import warnings

import numpy as np
import pytest

from pbdqp import Controller, reproduce
from pbdqp.geometry import Box, Capsule, Plane, Sphere
from pbdqp.geometry.tangents import way_round, way_round_py
from pbdqp.qp import Collisions
from transport import box_on_path, transport, wall

TOLERANCE = 0.01  # m: grasp and release

#: (obstacle, whether the greedy controller without sliding is blocked by it, whether the slide's pass
#: is robust: the same under nanometre shifts of the object). On the two long walls that are not, the
#: slide is at a bifurcation: shifting the object by 1e-9 m (eight draws) moved the worst of grasp and
#: release between 0.5 and 24 mm (8 cm over the hand: reached in 6 of 8) and between 7.9 and 31 mm
#: (early: 7 of 8), on this tree and on the one before the kernel's hand-term factor (0.7–44 mm), and
#: a change of θ in its last bits decides it; the margin held in every run.
PASSABLE = {
    "a long wall halfway, its top 3 cm over the hand": (lambda: wall(0.5, 0.03, 0.4), True, True),
    "a long wall halfway, 8 cm over the hand": (lambda: wall(0.5, 0.08, 0.4), True, False),
    "a short wall halfway, 3 cm over the hand": (lambda: wall(0.5, 0.03, 0.12), True, True),
    "a short tall wall near the grasp": (lambda: wall(0.4, 0.06, 0.16), True, True),
    "a 6 cm box on the path halfway": (lambda: box_on_path(0.5, 0.06), True, True),
    "a long wall early, 3 cm over the rising hand": (lambda: wall(0.35, 0.03, 0.4), False, False),
    "an 8 cm box on the path early": (lambda: box_on_path(0.4, 0.08), False, True),
}


def u_of_walls(depth: float):
    """Three 2 cm walls 30 cm over the hand halfway through the transport: one across the travel
    3 cm beyond the hand, two along it 30 cm apart, ``depth`` m long, open towards the hand: a
    concave trap the arm is driven into."""
    _, _, _, _, free, (grasp, release) = transport()
    x = free.x[:, :3]
    k = grasp + (release - grasp) // 2
    travel = np.r_[x[release, :2] - x[grasp, :2], 0.0]
    d = travel / np.linalg.norm(travel)
    side = np.array([-d[1], d[0], 0.0])
    height = x[k, 2] + 0.3
    centre = np.array([x[k, 0], x[k, 1], height / 2])
    across = int(abs(travel[0]) > abs(travel[1]))
    back, along = np.full(3, 0.02), np.full(3, 0.02)
    back[across], back[2] = 0.3, height
    along[1 - across], along[2] = depth, height
    return [Box(centre + 0.03 * d, back, name="back"),
            Box(centre + 0.15 * side - (depth / 2 - 0.03) * d, along, name="left"),
            Box(centre - 0.15 * side - (depth / 2 - 0.03) * d, along, name="right")]


def _quietly(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a held motion's divergence, said by its own warning
        return reproduce(*args, **kwargs)


def _errors(rep):
    return {m["kind"]: m["error"] for m in rep.moments if m["kind"] in ("grasp", "release")}


@pytest.mark.parametrize("name", list(PASSABLE))
def test_the_greedy_controller_slides_round_a_convex_obstacle(name):
    """Without sliding the greedy controller stops at five of these (``blocked``) and passes two
    (the QP's projection of a rising hand); with sliding it passes the five robust ones (grasp and
    release within 1 cm, nothing blocked), and on the two long walls whose pass hangs on the last
    bits (PASSABLE) it either passes so or says what blocked it, never a silent miss; every posture
    ≥ the margin on the URDF's meshes (coal)."""
    make, blocks, robust = PASSABLE[name]
    task, skill, robot, o, free, _ = transport()
    obstacle = make()
    held, sliding = Collisions(robot, [obstacle]), Collisions(robot, [obstacle], slide=True)
    assert sliding.clearances(free.theta).min() < sliding.margin  # the learned motion comes within the margin
    greedy = _quietly(skill, robot, o, constraints=[held])
    assert (greedy.blocked is not None) == blocks and greedy.reached != blocks
    rep = _quietly(skill, robot, o, constraints=[sliding])
    if robust or rep.reached:
        assert rep.reached and rep.blocked is None, rep.missed
        errors = _errors(rep)
        assert set(errors) == {"grasp", "release"} and max(errors.values()) <= TOLERANCE, errors
    else:
        assert rep.blocked is not None and rep.blocked["obstacle"] == obstacle.name and "blocked by the obstacle" in rep.missed, rep.missed
    clear = sliding.clearances(rep.theta, geometry="meshes").min(axis=1)
    assert clear.min() >= sliding.margin, clear.min()


@pytest.mark.parametrize("make", [lambda: [wall(0.5, 0.4, 1.2)], lambda: u_of_walls(0.3)],
                         ids=["a wall 1.2 m long, 40 cm over the hand", "a U of three walls"])  # made when run, not collected
def test_where_there_is_no_way_round_it_says_blocked_and_keeps_the_margin(make):
    """Local by nature: a wall the arm cannot pass over nor round, and a U of walls it is driven
    into, hold the arm; it is reported blocked (never reached) and the margin holds at every
    posture (the fitted balls, which contain the meshes) also without sliding, where the arm swept
    along the U's walls and crept into them by ~0.5 mm a step before the distance rows were
    corrected by what the steps' arcs missed (-1.4 mm: inside)."""
    obstacles = make()
    task, skill, robot, o, free, _ = transport()
    for slide in (True, False):
        walls = Collisions(robot, obstacles, slide=slide)
        rep = _quietly(skill, robot, o, constraints=[walls])
        assert not rep.reached and rep.blocked is not None and rep.blocked["obstacle"] in {ob.name for ob in obstacles}
        assert "blocked by the obstacle" in rep.missed
        assert walls.clearances(rep.theta).min() >= walls.margin - 1e-6, (slide, walls.clearances(rep.theta).min())


def test_the_compiled_sliding_step_is_the_python_one():
    """The compiled rollout's pushes and corrections (numba) and the Python step's (a QP built in
    Python, the same active-set solver, the pushes and corrections through
    Collisions.pushes/arc_corrected) give the same motion; and the sliding changes it (the pushes
    were taken)."""
    task, skill, robot, o, free, _ = transport()
    obstacle = wall(0.5, 0.03, 0.4)
    sliding = Collisions(robot, [obstacle], slide=True)
    compiled = _quietly(skill, robot, o, constraints=[sliding])
    python = _quietly(skill, robot, o, constraints=[sliding], engine="python")
    assert compiled.stats["engine"] == "numba" and "engine" not in python.stats  # (the Python path names no engine)
    assert compiled.theta.shape == python.theta.shape and np.abs(python.theta - compiled.theta).max() <= 1e-8
    held = _quietly(skill, robot, o, constraints=[Collisions(robot, [obstacle])])
    n = min(len(held.theta), len(compiled.theta))
    assert np.abs(held.theta[:n] - compiled.theta[:n]).max() > 0.1


def test_the_controller_slides_online():
    """The Controller ticking at 0.37 of the skill's step with a sliding Collisions (the compiled
    tick: the rollout's own step) passes the short wall that holds it without sliding (release
    0.8 mm from the spot), and keeps the margin on the meshes. (Ticking finer than the skill's
    steps it slides less surely than reproduce(): of the placements above, the two 3 cm walls are
    passed at this dt, the 6 cm box misses the release by 10.4 mm, the 8 cm wall is held.)"""
    task, skill, robot, o, free, _ = transport()
    obstacle = wall(0.5, 0.03, 0.12)
    dt = 0.37 * float(skill.t[1] - skill.t[0])
    for slide in (False, True):
        walls = Collisions(robot, [obstacle], slide=slide)
        ctrl = Controller(skill, robot, constraints=[walls])
        theta = [ctrl.reset(o)]
        while not ctrl.done:
            theta.append(ctrl.step(theta[-1], dt=dt))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reached = ctrl.outcome(theta[-1])[0]
        assert reached == slide
        assert walls.clearances(np.array(theta)[::3], geometry="meshes").min() >= walls.margin


def test_the_way_round_a_box_a_ball_and_a_plane():
    """Hand-worked directions (both the plain formula and its compiled form): a wall 2 cm thick
    across x, 40 cm long in y, 30 cm tall, centred at the origin."""
    box = Box([0.0, 0.0, 0.0], [0.02, 0.4, 0.3]).params
    kind = Box.kind
    for formula in (way_round_py, way_round):
        def way(c, n, v, obstacle=box, k=kind):
            t = np.empty(3)
            found = formula(c[0], c[1], c[2], k, np.asarray(obstacle, float), np.asarray(n, float), np.asarray(v, float), t)
            return found, t
        # pressed straight into the face x = −0.01, 3 cm under the top: over the top (the sides 20 cm away)
        found, t = way([-0.05, 0.0, 0.12], [-1, 0, 0], [1, 0, 0])
        assert found and np.allclose(t, [0, 0, 1])
        # 2 cm from the side edge y = 0.2: round that side
        found, t = way([-0.05, 0.18, 0.0], [-1, 0, 0], [1, 0, 0])
        assert found and np.allclose(t, [0, 1, 0])
        # on top, 2 mm past the near edge, pulled forward and down: forward (the far edge 1.8 cm away, the near 2 mm)
        found, t = way([-0.008, 0.0, 0.2], [0, 0, 1], [1, 0, -1])
        assert found and np.allclose(t, [1, 0, 0])
        # a ball pulled at its centre: the tangential part of +z; pulled with a tangential part: that part
        sphere = Sphere([0.0, 0.0, 0.0], 0.1)
        found, t = way([0.2, 0.0, 0.0], [1, 0, 0], [-1, 0, 0], sphere.params, sphere.kind)
        assert found and np.allclose(t, [0, 0, 1])
        found, t = way([0.2, 0.0, 0.0], [1, 0, 0], [-1, 0.5, 0], sphere.params, sphere.kind)
        assert found and np.allclose(t, [0, 1, 0])
        capsule = Capsule([0.0, 0.0, -0.2], [0.0, 0.0, 0.2], 0.05)  # axis z
        found, t = way([0.2, 0.0, 0.0], [1, 0, 0], [-1, 0, 0], capsule.params, capsule.kind)
        assert found and np.allclose(t, [0, 0, 1])
        # a half-space has no edge to go round
        plane = Plane([0.0, 0.0, 0.0])
        found, _ = way([0.0, 0.0, 0.1], [0, 0, 1], [0, 0, -1], plane.params, plane.kind)
        assert not found


def test_bad_slide_arguments():
    task, skill, robot, o, free, _ = transport()
    obstacle = wall(0.5, 0.03, 0.4)
    with pytest.raises(TypeError, match="slide must be True or False"):
        Collisions(robot, [obstacle], slide="yes")
    with pytest.raises(ValueError, match="geometry='spheres'"):
        Collisions(robot, [obstacle], slide=True, geometry="meshes")
    with pytest.raises(ValueError, match="needs obstacles to slide along"):
        Collisions(robot, self_collision=True, slide=True)


def test_a_step_with_tasks_of_ones_own_keeps_the_margin_too():
    """The arcs' corrections also in the Python step of a user's own tasks (here the defaults and a
    task of no weight: the step the compiled one would take, built from the tasks in Python): the U
    of walls, without sliding, keeps the margin."""
    from pbdqp.qp import Task

    class Nothing(Task):
        name = "nothing"

        def residual(self, state):
            return state.S[:1].copy(), np.zeros(1), np.array([[0.0]])

    task, skill, robot, o, free, _ = transport()
    walls = Collisions(robot, u_of_walls(0.3))
    rep = _quietly(skill, robot, o, constraints=[walls], extra_tasks=[Nothing()])
    assert "engine" not in rep.stats and not rep.reached  # the Python path
    assert walls.clearances(rep.theta).min() >= walls.margin - 1e-6


def test_two_collision_constraints_of_one_name_are_corrected_each_on_its_own_rows():
    """Two Collisions (two walls, the same name: one obstacle each) take the Python path (the
    compiled step has one distance model); each one's rows are corrected by that constraint, found
    by which constraint gave them, not by name (which had handed each the other's rows too)."""
    task, skill, robot, o, free, _ = transport()
    a, b = Collisions(robot, [wall(0.5, 0.03, 0.12, name="a")]), Collisions(robot, [wall(0.45, 0.5, 0.05, name="b")])
    assert a.name == b.name
    rep = _quietly(skill, robot, o, constraints=[a, b])
    assert "engine" not in rep.stats
    assert min(a.clearances(rep.theta).min(), b.clearances(rep.theta).min()) >= a.margin - 1e-6

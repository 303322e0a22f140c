"""Obstacles and self-collision in the controller: the Panda's cube task past a wall the
demonstrations never saw, and Baxter's arms driven to cross."""

import types
import warnings

import numpy as np
import pytest
import qpsolvers

from pbdqp import Controller, optimize_trajectory, reproduce
from pbdqp.errors import DivergenceWarning
from pbdqp.qp import Collisions
from pbdqp.scenes import load
from pbdqp.scenes.evaluate import outcome
from learned import learned


@pytest.fixture(scope="module")
def wall_task():
    task, skill = learned("panda_wall")
    return task, task.robot, skill, np.array(task.scene["object"]["position"])


def test_the_wall_is_kept_clear_and_the_task_done(wall_task):
    """Without Collisions the learned path cuts the wall (coal on the URDF's meshes < 0); with it
    every posture keeps the margin on the meshes and the grasp and the goal are within 1 cm;
    the compiled rollout equals the Python path (coal on the fitted balls) to 1e-8."""
    task, robot, skill, o = wall_task
    col = Collisions(robot, task.obstacles, margin=0.01)
    free = reproduce(skill, robot, o)
    assert col.clearances(free.theta, geometry="meshes").min() < 0
    rep = reproduce(skill, robot, o, constraints=[col])
    assert rep.stats["engine"] == "numba"
    clear = col.clearances(rep.theta, geometry="meshes")
    assert clear.min() >= col.margin
    assert (col.clearances(rep.theta) <= clear + 1e-9).all()  # the balls: never more clearance than the meshes
    res = outcome(rep, task.scene, robot)
    assert max(res["grasp_distance"].values()) <= 0.01 and max(res["goal_distance"].values()) <= 0.01, res
    python = reproduce(skill, robot, o, constraints=[col], engine="python")
    assert np.abs(python.theta - rep.theta).max() <= 1e-8


def test_distance_rows_are_the_derivative_of_the_distances(wall_task, rng):
    """The rows' ∂d/∂θ (pinocchio's joint Jacobians at the witness points) against central
    differences of coal's distances, for balls and for meshes."""
    task, robot, skill, o = wall_task
    for geometry in ("spheres", "meshes"):
        col = Collisions(robot, task.obstacles, margin=0.0, activation=10.0, geometry=geometry)
        theta = robot.rest + rng.uniform(-0.3, 0.3, robot.n_joints)
        g, d = col.rows(theta)
        found = [w[0] for pair in col.witnesses(theta)[0] for w in pair]
        assert np.allclose(d, found)
        fd = np.empty_like(g)
        for i in range(robot.n_joints):
            e = np.zeros(robot.n_joints)
            e[i] = 1e-6
            plus = [w[0] for pair in col.witnesses(theta + e)[0] for w in pair]
            minus = [w[0] for pair in col.witnesses(theta - e)[0] for w in pair]
            fd[:, i] = (np.array(plus) - np.array(minus)) / 2e-6
        assert np.allclose(g, fd, atol=1e-4), geometry


def test_the_controller_and_the_horizon_keep_the_margin(wall_task):
    """The Controller ticking at 0.37 of the skill's step (both engines equal) and the
    whole-horizon optimiser keep the margin on the meshes."""
    task, robot, skill, o = wall_task
    col = Collisions(robot, task.obstacles, margin=0.01)
    runs = {}
    for engine in ("auto", "python"):
        ctrl = Controller(skill, robot, constraints=[col], engine=engine)
        theta = [ctrl.reset(o)]
        dt = 0.37 * float(skill.t[1] - skill.t[0])
        while not ctrl.done:
            theta.append(ctrl.step(theta[-1], dt=dt))
        runs[engine] = np.array(theta)
    assert np.abs(runs["auto"] - runs["python"]).max() <= 1e-8
    assert col.clearances(runs["auto"][::3], geometry="meshes").min() >= col.margin
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DivergenceWarning)
        hz = optimize_trajectory(skill, robot, o, constraints=[col])
    assert col.clearances(hz.theta, geometry="meshes").min() >= col.margin - 1e-6


def test_bad_collision_arguments(wall_task, hoap2):
    task, robot, _, _ = wall_task
    with pytest.raises(ValueError, match="needs obstacles or self_collision"):
        Collisions(robot)
    with pytest.raises(ValueError, match="geometry must be one of"):
        Collisions(robot, task.obstacles, geometry="mesh")
    with pytest.raises(ValueError, match="activation"):
        Collisions(robot, task.obstacles, margin=0.2, activation=0.1)
    with pytest.raises(ValueError, match="pbdqp.geometry obstacles"):
        Collisions(robot, [{"shape": "box"}])
    with pytest.raises(ValueError, match="no collision body or link 'hand'"):
        Collisions(robot, task.obstacles, self_collision=True, ignore=[("hand", "panda_link1")])
    with pytest.raises(ValueError, match="no <collision> geometry"):
        Collisions(hoap2, task.obstacles)


def cross(robot, constraints, goals, steps=60, gain=0.3):
    """Drive both hands towards ``goals`` (3 n_hands,): per step the least-squares joint step
    towards them (damped), within the joint limits and ``constraints`` (daqp)."""
    theta = robot.rest.copy()
    path = [theta]
    n = robot.n_joints
    for _ in range(steps):
        x, J = robot.hands_and_jacobian(theta)
        P = J.T @ J + 1e-3 * np.eye(n)
        q = -J.T @ (gain * (goals - x))
        state = types.SimpleNamespace(theta=theta, S=np.eye(n), lag=np.zeros(n), robot=robot, hold=True)
        rows = [c.inequalities(state) for c in constraints]
        rows = [r for r in rows if r is not None]
        lo, hi = robot.lower - theta, robot.upper - theta
        G = np.vstack([r[0] for r in rows]) if rows else None
        h = np.concatenate([r[1] for r in rows]) if rows else None
        u = qpsolvers.solve_qp(P, q, G, h, lb=np.maximum(lo, -0.1), ub=np.minimum(hi, 0.1), solver="daqp")
        theta = theta + u
        path.append(theta)
    return np.array(path)


def test_baxter_arms_crossing_keep_apart():
    """Each gripper sent to the other's side: without self-collision rows the arms meet (coal,
    meshes < 0); with them every posture keeps the margin between the arms."""
    robot = load("baxter_box").robot
    col = Collisions(robot, self_collision=True, margin=0.02)
    arms = [i for i, (a, b) in enumerate(col.self_pairs)
            if {col.model.bodies[a].link[:4], col.model.bodies[b].link[:4]} in ({"righ", "left"}, {"r_gr", "l_gr"},
                                                                                   {"righ", "l_gr"}, {"r_gr", "left"})]
    assert arms, "the pairs between the two arms are watched"
    x0 = robot.hands(robot.rest)
    goals = np.concatenate([x0[3:] * [1, 1, 1] + [0, -0.15, 0], x0[:3] + [0, 0.15, 0]])
    goals[1], goals[4] = 0.15, -0.15  # right gripper to y = +0.15, left to −0.15
    free = cross(robot, [], goals)
    assert col.clearances(free[::4], geometry="meshes")[:, arms].min() < 0
    kept = cross(robot, [col], goals)
    assert col.clearances(kept[::2], geometry="meshes").min() >= col.margin


def test_the_compiled_clearances_and_rows_are_coals(wall_task, rng):
    """The fitted balls' compiled distances (pbdqp.kinematics.clearance: what the planner's checks,
    the horizon's line search and the rows use) against coal's on the same balls, at random
    postures, with the wall and the arm's self-collision pairs."""
    task, robot, skill, o = wall_task
    col = Collisions(robot, task.obstacles, self_collision=True, activation=0.3)
    thetas = robot.rest + rng.uniform(-0.5, 0.5, (4, robot.n_joints))
    assert np.allclose(col.clearances(thetas), col.clearances(thetas, compiled=False), rtol=0, atol=1e-12)
    for theta in thetas[:2]:
        (g, d), (g_coal, d_coal) = col.rows(theta), col.rows(theta, compiled=False)
        assert len(d) > 10 and np.allclose(d, d_coal, rtol=0, atol=1e-12) and np.allclose(g, g_coal, rtol=0, atol=1e-12)

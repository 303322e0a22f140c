"""What a reproduction keeps between calls (pbdqp.control.prepared, the judgement and boxes kept
with the skill, the compiled outcome of pbdqp.control.kernels.judging) changes nothing a user
reads: every outcome field equals the plain per-call computation written out here (loops over
relations and steps, one constraint at a time, the demonstrations' raw arrays), on the shipped
tasks, on a skill fresh from its file (no caches), on a repeated call (all cached) and in a batch."""

import warnings

import numpy as np
import pytest

from learned import learned
from pbdqp import Skill, reproduce, reproduce_batch
from pbdqp.control.agreement import demonstrated_values, moments, placements, relation_rows
from pbdqp.control.metric import targets
from pbdqp.control.outcome import OUTSIDE_MARGIN, START_MARGIN, divergence_steps, relations
from pbdqp.qp import robot_limits
from pbdqp.scenes import grasp_points
from pbdqp.util.on_read import OnRead


def plain_limited(theta, t, constraints, robot):
    """Steps at a speed bound or speeding up at an acceleration bound, constraint by constraint."""
    dt = np.diff(t)
    v = np.diff(theta, axis=0) / dt[:, None]
    out = np.zeros(len(v), bool)
    for c in constraints:
        vel, acc = c.step_bounds(robot), c.acceleration_bounds(robot)
        for j in range(len(v)):
            prev = v[j - 1] if j > 0 else np.zeros_like(v[j])
            for i in range(v.shape[1]):
                if vel is not None and abs(v[j, i]) >= vel[i] * (1 - 1e-6):
                    out[j] = True
                if acc is not None and abs(v[j, i]) > abs(prev[i]) + 1e-12 and abs(v[j, i] - prev[i]) >= acc[i] * dt[j] * (1 - 1e-6):
                    out[j] = True
    return out


def plain_judge(skill, robot, x, y, o):
    """(reached, final errors, moment errors, divergence) relation by relation, moment by moment
    (then placement by placement: the object o carried by the hand from grasp to release) and step
    by step, from the demonstrations' raw arrays."""
    tg = targets(skill)
    rels = relations(skill, robot.hand_names, relation_rows(skill))
    values = demonstrated_values(skill)
    final, ok, reason, errors_at = {}, True, None, []

    def within(sigma):  # 1 cm, or 3 σ where wider
        return max(0.01, 3 * sigma)

    for moment in moments(skill):
        rel = rels[moment.relation]
        v = (x if rel.variable == "x" else y)[moment.step, rel.rows]
        error = float(np.linalg.norm(v - moment.target))
        errors_at.append(error)
        ok &= error <= within(moment.sigma)
        if moment.step == skill.T - 1:
            end = values[rel.variable][:, -1, rel.rows].mean(axis=0)
            final[rel.name] = {"error": float(np.linalg.norm((x if rel.variable == "x" else y)[-1, rel.rows] - end)),
                               "tolerance": within(moment.sigma)}
    for placed in placements(skill):
        rel = rels[placed.relation]
        v = x if rel.variable == "x" else y
        carried = v[placed.release, rel.rows] - v[placed.grasp, rel.rows]
        if placed.world:
            carried = carried + o[3 * placed.hand:3 * placed.hand + 3]
        error = float(np.linalg.norm(carried - placed.target))
        errors_at.append(error)
        ok &= error <= within(placed.sigma)
    run_length = divergence_steps(skill.T)
    for name in final:
        rel = next(r for r in rels if r.name == name)
        A = tg.A[rel.variable][rel.rows]
        mean = tg.xi_hat[rel.variable] @ A.T + tg.mean[rel.variable][rel.rows]
        cov = A @ np.linalg.inv(tg.W[rel.variable]) @ A.T
        sigma = np.sqrt(np.linalg.eigvalsh(cov)[:, -1])
        v = (x if rel.variable == "x" else y)[:, rel.rows]
        errors = np.array([np.linalg.norm(v[j] - mean[j]) for j in range(len(v))])
        run = 0
        for j in range(len(v) - 1):
            outside = errors[j] > 0.01 + 3 * sigma[j]
            run = run + 1 if errors[j + 1] - errors[j] > 1e-9 and outside else 0
            if run >= run_length and reason is None:
                reason = (rel.name, j + 1 - run, j + 1)
    return ok, final, errors_at, reason


def plain_extrapolated(skill, o):
    """Whether the object lies more than OUTSIDE_MARGIN outside the box of the demonstrated ones."""
    objects = skill.demos.objects[:, :3]
    gap = np.maximum(objects.min(axis=0) - o[:3], 0) + np.maximum(o[:3] - objects.max(axis=0), 0)
    return float(np.linalg.norm(gap)) > OUTSIDE_MARGIN


def assert_same(a, b):
    assert a.reached == b.reached and a.diverged == b.diverged and a.extrapolation == b.extrapolation
    assert a.final_error == b.final_error and a.stats["limited_time"] == b.stats["limited_time"]
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(a.H, b.H)


@pytest.mark.parametrize("name", ["chess", "bucket", "sugar_right", "chess_goal"])
def test_the_outcome_is_the_plain_per_call_one(name, tmp_path):
    """On the clock (phase=False: the plain judgement written out here takes step j at row j)."""
    task, skill = learned(name)
    robot = task.robot
    skill.save(tmp_path / "skill.npz")
    fresh = Skill.load(tmp_path / "skill.npz")  # nothing kept yet
    rng = np.random.default_rng(7)
    positions = [np.array(p, float) for p in task.scene["test"]["positions"]]
    theta0 = np.clip(task.demos.theta[0, 0] + rng.uniform(-0.3, 0.3, robot.n_joints), robot.lower + 0.05, robot.upper - 0.05)
    lo, hi = task.demos.theta[:, 0].min(axis=0), task.demos.theta[:, 0].max(axis=0)
    assert np.max(np.maximum(lo - theta0, theta0 - hi)) > START_MARGIN  # the start is said to be outside
    seen_limited = seen_outside = seen_diverged = False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        far = positions[0] + [0.3, 0.0, 0.0]  # the hand runs away from the piece: divergence
        for p, start in [(p, None) for p in positions] + [(positions[0], theta0), (far, None)]:
            o = grasp_points(task.scene, p, robot)
            frames = None
            if skill.frames is not None and "goal" in skill.frames:
                frames = {"goal": task.demos.frames["goal"][0]}
            first = reproduce(fresh, robot, o, theta0=start, frames=frames, phase=False)
            again = reproduce(skill, robot, o, theta0=start, frames=frames, phase=False)  # all kept by now
            # the moments and final errors are built at their first read (a miss reads the moments to say what blocked it)
            assert isinstance(again.__dict__["_final_error"], OnRead)
            assert isinstance(again.__dict__["_moments"], OnRead) or not again.reached
            assert_same(first, again)
            ok, final, errors_at, reason = plain_judge(skill, robot, again.x, again.y, again.object_position)
            assert again.reached == ok and again.final_error.keys() == final.keys() and again.moments is again.moments
            for rel, f in final.items():
                assert again.final_error[rel] == pytest.approx(f, abs=1e-15)
            assert [m["error"] for m in again.moments] == pytest.approx(errors_at, abs=1e-15)
            if reason is None:
                assert again.diverged is None
            else:
                rel, start_step, end_step = reason
                assert again.diverged.startswith(f"{rel} moved away") and f"steps {start_step}–{end_step}" in again.diverged
            limited = plain_limited(again.theta, again.t, robot_limits(robot), robot)
            assert again.stats["limited_time"] == pytest.approx(float(np.diff(again.t)[limited].sum()), abs=1e-15)
            assert ("object" in again.extrapolation or "object (hand r_hand)" in again.extrapolation) == plain_extrapolated(skill, o)
            assert ("start posture" in again.extrapolation) == (start is not None)
            seen_limited |= again.stats["limited_time"] > 0
            seen_outside |= bool(again.extrapolation)
            seen_diverged |= again.diverged is not None
        batch = reproduce_batch(skill, robot, np.array([grasp_points(task.scene, p, robot) for p in positions]),
                                frames=None if frames is None else {k: np.stack([v] * len(positions)) for k, v in frames.items()}, phase=False)
        for b, p in enumerate(positions):
            one = reproduce(skill, robot, grasp_points(task.scene, p, robot), frames=frames, phase=False)
            np.testing.assert_allclose(batch.theta[b], one.theta, atol=1e-12)
            assert batch.reached[b] == one.reached and batch.diverged[b] == one.diverged
            assert batch.moments["error"][b] == pytest.approx([m["error"] for m in one.moments], abs=1e-12)
            assert batch.final_error["error"][b] == pytest.approx([one.final_error[r]["error"] for r in batch.final_error["relations"]], abs=1e-12)
    assert seen_limited and seen_outside and (seen_diverged or name != "chess")  # every rule was exercised


def test_a_changed_user_constraint_is_seen_at_the_next_call():
    """Only the robot's own limits are kept between calls as objects: a user's constraint is read at
    each call (changed in place, it is seen; changed back, the assembly kept under its old values
    gives the first motion again, bit for bit)."""
    from pbdqp.qp import JointLimits

    task, skill = learned("chess")
    robot = task.robot
    o = grasp_points(task.scene, task.scene["object"]["position"], robot)
    limits = JointLimits(lower=robot.lower, upper=robot.upper)
    wide = reproduce(skill, robot, o, constraints=[limits], limits=False)
    lower0, upper0 = float(limits.lower[0]), float(limits.upper[0])
    limits.upper[0] = limits.lower[0] = float(wide.theta[0, 0])  # the torso held where it starts
    held = reproduce(skill, robot, o, constraints=[limits], limits=False)
    assert np.ptp(wide.theta[:, 0]) > 1e-3 and np.ptp(held.theta[:, 0]) <= 1e-9
    limits.lower[0], limits.upper[0] = lower0, upper0
    again = reproduce(skill, robot, o, constraints=[limits], limits=False)
    np.testing.assert_array_equal(again.theta, wide.theta)


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_a_users_posture_bounds_clip_the_learned_start():
    """The learned start θ̂_0 = A^θ ξ̂^θ_0 + θ̄ is clipped into each user's JointLimits in turn (the
    compiled path clips into the rows' intersection: the same numbers), on both engines; a given
    θ0 is used as it is."""
    from pbdqp.qp import JointLimits

    task, skill = learned("chess")
    robot = task.robot
    o = grasp_points(task.scene, task.scene["object"]["position"], robot)
    tg = targets(skill)
    start = tg.A["theta"] @ tg.xi_hat["theta"][0] + tg.mean["theta"]
    upper, lower = robot.upper.copy(), robot.lower.copy()
    upper[1] = max(start[1] - 0.05, robot.lower[1] + 0.01)  # below the learned start: clipped down
    lower[6] = min(start[6] + 0.03, robot.upper[6] - 0.01)  # above it: clipped up
    boxes = [JointLimits(upper=upper), JointLimits(lower=lower)]
    expected = np.clip(np.clip(start, robot.lower, upper), lower, robot.upper)
    assert abs(expected[1] - start[1]) > 0.01 and abs(expected[6] - start[6]) > 0.01
    for engine in ("auto", "python"):
        rep = reproduce(skill, robot, o, constraints=boxes, limits=False, engine=engine)
        np.testing.assert_array_equal(rep.theta[0], expected)
    given = robot.clip(start + 0.01)
    np.testing.assert_array_equal(reproduce(skill, robot, o, constraints=boxes, limits=False, theta0=given).theta[0], given)


@pytest.mark.parametrize("name", ["chess", "chess_goal"])  # the paper's skill, and a task-parameterized one (posed targets)
def test_nothing_derived_is_written_into_the_users_skill_and_all_of_it_goes_with_the_skill(name):
    """What reproduce() derives from a skill (targets, moments, plans, the kernel's arrays) is kept
    beside it (pbdqp.util.derived), not in it: the skill's attributes are what it was made with, before
    and after calls of every path; and when the user lets go of the skill and the robot, nothing
    derived keeps either alive."""
    import gc
    import weakref

    from pbdqp import Controller, learn, reproduce
    from pbdqp.scenes import load
    from pbdqp.scenes.folders import grasp_points, nominal_frames, task_parameterized
    from pbdqp.util.derived import derived_of

    task = load(name)
    skill, robot = learn(task.demos), task.robot
    made_with, robot_had = set(vars(skill)), set(vars(robot))
    centre = np.array(task.scene["object"]["position"], float)
    frames = nominal_frames(task.scene, centre) if task_parameterized(task.scene) else None
    o = grasp_points(task.scene, centre, robot)
    reproduce(skill, robot, o, frames=frames)
    reproduce(skill, robot, o, frames=frames, engine="python")
    controller = Controller(skill, robot)
    controller.step(controller.reset(o, frames=frames))
    assert set(vars(skill)) == made_with, set(vars(skill)) - made_with
    assert set(vars(robot)) - robot_had <= {"_collision", "_reach_floats"}  # only the Robot's own lazy attributes
    assert derived_of(skill)  # it was derived, and kept beside the skill
    refs = [weakref.ref(skill), weakref.ref(robot)]
    del skill, robot, controller, task
    gc.collect()
    assert [r() for r in refs] == [None, None]  # the table keeps neither alive

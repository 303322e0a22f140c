"""Honest outcomes of a reproduction: is its context inside what was demonstrated, did it reach what
the demonstrations agree on, did it run away from its target.

Three rules, each written once and used by :func:`pbdqp.reproduce`, :func:`pbdqp.reproduce_batch`
and :class:`pbdqp.Controller`:

- **Extrapolation** (:func:`extrapolation`): the context is compared with the demonstrations' own
  (kept in the skill, ``skill.demos``). The object's point for each hand and every other task
  frame's origin against the axis-aligned box of the demonstrated ones: outside by more than
  :data:`OUTSIDE_MARGIN` (1 mm) is extrapolated, said in millimetres and in multiples of the box's
  largest extent (its "spread"); a given start posture against the box of the demonstrated start
  postures, joint by joint (more than :data:`START_MARGIN`, 0.01 rad, outside).
- **Reached** (:func:`judge`): each hand's position in the world (x) and seen from every frame
  (y, eq. 1) is a *relation*. Every moment the demonstrations agree on a relation — the grasp's
  closing, the release, a via-point, the end (:func:`pbdqp.control.agreement.moments`: 3 σ ≤ 2 cm
  where σ is narrowest, σ the largest standard deviation of the demonstrations' own values) — is
  judged at its step: met when the relation is within :func:`tolerance` (:data:`REACH_TOLERANCE`,
  1 cm, or the demonstrations' own 3 σ where wider) of the demonstrations' mean there; and where a hand carried the object, where the object lands
  (:func:`pbdqp.control.agreement.placements`). ``reached``
  is True when every moment is met (and when there is none); the moments missed are said with
  their relation, step, time and error (:func:`missed`). A hand that never took the object is a
  miss at the grasp even when it ends where the demonstrations end. Relations the demonstrations
  vary (the hand in the world when the object moves) are not judged: they follow the context.
  A skill that kept no demonstrations is judged on its learned means and covariances instead.
- **Divergence** (:func:`judge`, :func:`diverged_at`): one of the relations agreed at the end whose error to its step's
  learned mean r̂_j = A ξ̂_j + v̄ (GMR), while outside its tolerance (1 cm + 3 σ_j, σ_j of the
  learned covariance A Σ̂_j Aᵀ), grows at every step for
  :func:`divergence_steps` steps in a row (a tenth of the skill, at least 10) is flagged, with the
  relation, the steps and the errors: the reproduction is off and moving further away.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import operator

import numpy as np

from ..kinematics.compiled import kernel_array
from ..learning.frames import OBJECT
from ..util.on_read import OnRead
from .agreement import SIGMAS
from .kernels import judging

#: Metres: a relation is met at the end within this, plus 3 standard deviations.
REACH_TOLERANCE = 0.01
#: Metres: how far outside the box of the demonstrated object points (frame origins) is extrapolated.
OUTSIDE_MARGIN = 0.001
#: Radians: how far outside the box of the demonstrated start postures a given start is extrapolated.
START_MARGIN = 0.01
#: Metres: the least extent a box's spread is counted with (a context demonstrated at one point).
MIN_SPREAD = 0.001


@dataclass(frozen=True)
class Relation:
    """One hand seen in one frame: ``variable`` "x" (the world) or "y", its three coordinates
    from ``start`` on."""

    name: str
    variable: str
    start: int

    @property
    def rows(self) -> slice:
        return slice(self.start, self.start + 3)


def relations(skill, hand_names, rows) -> list[Relation]:
    """The hand relations ``rows`` of a skill (:func:`pbdqp.control.agreement.relation_rows`): every
    hand's position in the world (x), then seen from every frame (y: the object, then the skill's
    other task frames); orientation coordinates are not relations (they have no metres)."""
    frames, n_x = skill.frames or [OBJECT], skill.n_x
    return [Relation(f"hand {hand_names[k]} " + ("in the world" if var == "x" else f"from the {frames[start // n_x]}"),
                     var, start) for var, start, k in rows]


def judged(found, T: int):
    """(indices, targets, tolerances) of the relations the demonstrations agree on at the skill's
    end (its "end" moments among ``found``, :attr:`pbdqp.control.agreement.Agreement.moments`, of a
    skill of T steps): their index in :func:`pbdqp.control.agreement.relation_rows`, the
    demonstrations' mean at the last step (K, 3) and their tolerance there (K,) metres,
    :func:`tolerance` of their σ (the demonstrations'; without them, the learned one)."""
    end = [m for m in found if m.step == T - 1]
    return (np.array([m.relation for m in end], int), np.array([m.target for m in end]).reshape(-1, 3),
            np.array([tolerance(m.sigma) for m in end]))


def tolerance(sigma):
    """Metres: a relation is met at a moment within REACH_TOLERANCE of the demonstrations' mean,
    or within their own SIGMAS σ where that is wider (σ metres; a float, or an array of σ's).

    The demonstrations' mean is itself an estimate of the point they aim at; taking its
    uncertainty off (1.96 σ / √n) was measured on the generated scenes and not taken: it turned
    the one row of 1,500 outside the spread that said reached 0.08 mm beyond the scene's goal
    (9.97 mm from the mean, 10.05 mm from the goal) into a miss, and 45 rows whose grasp and goal
    the scene found met into misses too (iCub outside 19 → 55 of 300, HOAP-2 84 → 93)."""
    return np.maximum(REACH_TOLERANCE, SIGMAS * np.asarray(sigma, float))[()]


def divergence_steps(T: int) -> int:
    """Steps in a row of growing error that count as divergence: a tenth of the skill, at least 10."""
    return max(10, T // 10)


def _outside_box(points, box):
    """(outside (B, K), spreads (K,), one point): the distances of the points points[:, 3k:3k + 3]
    (B, 3K) to the axis-aligned boxes ``box`` = (lo (K, 3), hi (K, 3), spreads), metres
    (:func:`judging.box_distances`), the boxes' spreads, and whether each context's K points are one."""
    lo, hi, spreads = box
    if points.shape[1] < 3 * lo.shape[0]:
        raise ValueError(f"{lo.shape[0]} points of 3 coordinates each are compared with the demonstrated ones, "
                         f"got {points.shape[1]} coordinates")
    out = np.empty((points.shape[0], lo.shape[0]))
    same = judging.box_distances(kernel_array(points, float), lo, hi, out)
    return out, spreads, bool(same)


def _box(points) -> tuple:
    """(lo (K, 3), hi (K, 3), spreads (K,) list) of the points points[:, 3k:3k + 3] (D, 3K): their
    axis-aligned boxes and each box's largest extent (floored at MIN_SPREAD)."""
    points = np.asarray(points, float).reshape(len(points), -1, 3)
    lo, hi = kernel_array(points.min(axis=0), float), kernel_array(points.max(axis=0), float)
    return lo, hi, np.maximum((hi - lo).max(axis=1), MIN_SPREAD).tolist()


def _say_outside(out: list, outside, spread: float, name: str) -> None:
    """Write into each context's dict of ``out`` the entry ``name`` where ``outside`` (B,) metres
    (of a box of this spread) is beyond OUTSIDE_MARGIN."""
    for b, gap in enumerate(outside.tolist()):
        if gap > OUTSIDE_MARGIN:
            out[b][name] = {"outside": gap, "spread": spread, "times": gap / spread, "unit": "m"}


def demonstrated_boxes(skill) -> dict | None:
    """The boxes a context is compared with, from a skill's demonstrations (None without them):
    "one point" (the demonstrations gave one object point for every hand), "object" the boxes of
    every hand's demonstrated object points (lo (n_hands, 3), hi (n_hands, 3), spreads (n_hands,):
    :func:`_box`), "frames" name → the box of the frame's demonstrated origins (K = 1), "starts"
    (lo (n,), hi (n,)) of the demonstrated start postures (kept in the skill's plan:
    :attr:`pbdqp.control.plan.SkillPlan.boxes`)."""
    demos = skill.demos
    if demos is None:
        return None
    objects = np.asarray(demos.objects, float)
    n_hands = objects.shape[1] // 3
    points = [objects[:, 3 * k:3 * k + 3] for k in range(n_hands)]
    starts = np.asarray(demos.theta, float)[:, 0]
    return {"one point": all(np.array_equal(p, points[0]) for p in points), "object": _box(objects),
            "frames": {name: _box(T[:, :3, 3]) for name, T in demos.frames.items()},
            "starts": (starts.min(axis=0), starts.max(axis=0))}


def extrapolation(boxes, o, frames=None, theta0=None, joint_names=None, hand_names=None):
    """What of B contexts lies outside the demonstrated ones, per context: a list (B,) of dicts
    name → {"outside": distance (m; rad for the start posture), "spread": the demonstrated extent,
    "times": outside / spread, ...} ({} inside), or None when the skill kept no demonstrations.

    Parameters
    ----------
    boxes : the demonstrated boxes (:func:`demonstrated_boxes`, :attr:`pbdqp.control.plan.SkillPlan.boxes`)
    o : (B, 3 n_hands) the object's point for each hand, metres
    frames : dict name → (B, 4, 4), the task frames' poses ({} or None for the paper's skill)
    theta0 : (n_joints,) a given start posture, radians, or None (the learned one)
    joint_names, hand_names : the robot's, for the messages
    """
    if boxes is None:
        return None
    o = np.asarray(o, float)
    if o.ndim == 1:
        o = o[None]
    B, n_hands = o.shape[0], o.shape[1] // 3
    hand_names = hand_names or [str(k) for k in range(n_hands)]
    out = [{} for _ in range(B)]
    outside, spreads, same = _outside_box(o, boxes["object"])
    one_point = boxes["one point"] and same
    for k in range(1 if one_point else n_hands):  # the paper's one point for every hand is said once
        _say_outside(out, outside[:, k], spreads[k], "object" if one_point else f"object (hand {hand_names[k]})")
    for name, poses in (frames or {}).items():
        if name == OBJECT or name not in boxes["frames"]:
            continue
        outside, spreads, _ = _outside_box(np.asarray(poses, float)[:, :3, 3], boxes["frames"][name])
        _say_outside(out, outside[:, 0], spreads[0], f"frame {name}")
    if theta0 is not None:
        lo, hi = boxes["starts"]
        theta0 = np.asarray(theta0, float)
        gap = np.abs(theta0 - np.clip(theta0, lo, hi))
        i = int(np.argmax(gap))
        if gap[i] > START_MARGIN:
            spread = max(float(hi[i] - lo[i]), START_MARGIN)
            joint = joint_names[i] if joint_names else str(i)
            for entry in out:
                entry["start posture"] = {"outside": float(gap[i]), "spread": spread, "times": float(gap[i]) / spread,
                                          "unit": "rad", "joint": joint}
    return out


def describe(extrapolated: dict) -> str:
    """One sentence of a context's extrapolation (a dict of :func:`extrapolation`)."""
    parts = []
    for name, e in extrapolated.items():
        if e["unit"] == "m":
            parts.append(f"the {name} is {1e3 * e['outside']:.0f} mm outside the demonstrated ones "
                         f"({e['times']:.1f}× their spread of {1e3 * e['spread']:.0f} mm)")
        else:
            parts.append(f"the start posture's joint {e['joint']} is {e['outside']:.2f} rad outside the demonstrated "
                         f"starts ({e['times']:.1f}× their spread of {e['spread']:.2f} rad)")
    return "; ".join(parts)


@dataclass(frozen=True, eq=False)
class Judgement:
    """What every reproduction of a skill is judged against, made once per skill, hand names and
    ``max_precision`` (:func:`judgement_of`, in the skill's plan): the relations, their columns in [x, y] (3 R,), their
    learned means (T, R, 3) (:func:`pbdqp.control.agreement.learned_spread`) and divergence
    tolerances REACH_TOLERANCE + SIGMAS σ (T, R) at every step; the relations agreed at the end
    ``keep`` (K,) with their demonstrated end (K, 3) and final tolerances (K,) (:func:`judged`);
    the M + P checks, the moments (:func:`pbdqp.control.agreement.moments`) then the placements
    (:func:`pbdqp.control.agreement.placements`), as the compiled pass reads them (``checks`` (M + P,
    5): relation, step, grasp step or −1, hand, in the world; ``check_targets`` (M + P, 3),
    :func:`pbdqp.control.kernels.judging.judge`); of the M + P judged (the placements at their release): steps (``judged_steps``),
    times seconds, tolerances
    (:func:`tolerance`), kinds and relation names; the steps in a row that count as divergence
    (:func:`divergence_steps`); the names of the watched relations, the clock's steps 0 … T − 1,
    and each judged entry of a reproduction's ``moments`` but its error and met
    (``moment_entries``), the tolerances as Python floats (``final_tolerances``,
    ``moment_tolerance_list``)."""

    relations: list
    columns: np.ndarray
    mean: np.ndarray
    tolerance: np.ndarray
    keep: np.ndarray
    end: np.ndarray
    final_tolerance: np.ndarray
    checks: np.ndarray
    check_targets: np.ndarray
    judged_steps: np.ndarray
    moment_times: np.ndarray
    moment_tolerances: np.ndarray
    moment_kinds: list
    steps: int
    keep_names: tuple
    moment_names: tuple
    clock_steps: np.ndarray
    moment_entries: tuple
    final_tolerances: tuple
    moment_tolerance_list: tuple


def judgement_of(skill, learned, ag, hand_names) -> Judgement:
    """The :class:`Judgement` of a skill against the learned spread of its targets ``learned``
    (:func:`pbdqp.control.agreement.learned_spread` of the metric's, :func:`pbdqp.control.metric.targets`:
    mean (T, R, 3), sigma (T, R)) and what its demonstrations agree on ``ag``
    (:class:`pbdqp.control.agreement.Agreement`), for a robot with hands ``hand_names`` (made once,
    in the skill's plan: :attr:`pbdqp.control.plan.SkillPlan.judgement`)."""
    rels = relations(skill, hand_names, ag.rows)
    keep, end, final_tolerance = judged(ag.moments, skill.T)
    mean, sigma = learned
    columns = np.array([rel.start + (0 if rel.variable == "x" else skill.n_x) + c for rel in rels for c in range(3)], int)
    found, placed = ag.moments, ag.placements
    moment_relations = np.array([m.relation for m in found], np.int64)
    steps = np.array([m.step for m in found] + [p.release for p in placed], np.int64)
    times = np.asarray(skill.t, float)[steps]
    tolerances = np.array([tolerance(m.sigma) for m in found] + [tolerance(p.sigma) for p in placed], float)
    kinds = [m.kind for m in found] + ["placement"] * len(placed)
    names = tuple(rels[r].name for r in moment_relations) + tuple(f"the object hand {hand_names[p.hand]} carried"
                                                                 + ("" if p.world else ", from its start") for p in placed)
    entries = tuple({"relation": name, "kind": kind, "step": step, "time": time, "error": None, "tolerance": tol, "met": None}
                    for name, kind, step, time, tol in zip(names, kinds, steps.tolist(), times.tolist(), tolerances.tolist()))
    checks = np.array([(m.relation, m.step, -1, -1, 0) for m in found]
                      + [(p.relation, p.release, p.grasp, p.hand, int(p.world)) for p in placed], np.int64).reshape(-1, 5)
    check_targets = np.array([m.target for m in found] + [p.target for p in placed], float).reshape(-1, 3)
    return Judgement(rels, kernel_array(columns, np.int64), kernel_array(mean, float),
                     kernel_array(REACH_TOLERANCE + SIGMAS * sigma, float), kernel_array(keep, np.int64),
                     kernel_array(end, float), final_tolerance, checks, check_targets, steps, times, tolerances, kinds,
                     divergence_steps(skill.T), tuple(rels[r].name for r in keep), names,
                     np.arange(skill.T, dtype=np.int64), entries, tuple(np.asarray(final_tolerance, float).tolist()),
                     tuple(tolerances.tolist()))


def judge(J: Judgement, x, y, objects, steps=None, on_read: bool = False) -> tuple:
    """(reached, final errors, moments, divergence) of reproductions x (..., T', n_x), y (..., T',
    n_x · P) (y in the frames' axes, as :attr:`Reproduction.y`) at the skill's ``steps`` (T',)
    (default 0 … T' − 1), with the object's point per hand ``objects`` (..., 3 n_hands), or per
    posture (..., T', 3 n_hands) (an object tracked while it moves), metres.

    - reached (...) bool: every moment of agreement (:func:`pbdqp.control.agreement.moments`) met,
      its relation within its tolerance of the demonstrations' mean at its step (a moment the
      steps have not come to is not met), and every placement
      (:func:`pbdqp.control.agreement.placements`: kind "placement", at the release's step) met,
      the object's point at the grasp carried by the hand to the release within its tolerance of
      where the demonstrations put it;
    - final errors, of the relations agreed at the end, at the last step against the demonstrated
      end (one context: relation name → {"error": m, "tolerance": m}; a batch: {"relations": names,
      "error": (B, K), "tolerance": (K,)});
    - moments (one context: a list of {"relation", "kind", "step", "time", "error", "tolerance",
      "met"}, error NaN where not come to; a batch: {"relations", "kinds", "steps", "times",
      "error": (B, M), "tolerance": (M,), "met": (B, M)});
    - the divergence reason (one context: str or None; a batch: a list).

    What depends on the skill alone is its :class:`Judgement` ``J`` (:func:`judgement_of`, the
    skill plan's), made once; every error, the moments' postures and the runs of growing error are
    found in one compiled pass
    (:func:`pbdqp.control.kernels.judging.judge`). With ``on_read``, one context's final errors and
    moments are :class:`pbdqp.util.on_read.OnRead` of :func:`final_errors` and :func:`moment_entries`
    (for fields computed at their first read: a loop of reproductions that reads only ``reached``
    does not build their dicts); reached and the divergence are computed as always."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    batch = x.shape[:-2]
    T = x.shape[-2]
    if batch:
        x, y = kernel_array(x.reshape((-1, T, x.shape[-1]))), kernel_array(y.reshape((-1, T, y.shape[-1])))
    else:
        x, y = kernel_array(x[None]), kernel_array(y[None])
    at = J.clock_steps[:T] if steps is None else kernel_array(steps, np.int64)
    if at.shape != (T,) or (T and not 0 <= at[0] <= at[-1] < len(J.clock_steps)):  # the compiled pass reads mean[steps]
        raise ValueError(f"judge takes {T} postures at skill steps 0 … {len(J.clock_steps) - 1} in order, got "
                         f"{'no steps' if steps is None else f'steps of shape {at.shape}'} for them")
    N = x.shape[0]
    objects = np.asarray(objects, float)
    if objects.ndim == len(batch) + 1:  # one point per context: the same at every posture
        objects = objects[..., None, :]
    objects = kernel_array(objects.reshape((N,) + objects.shape[-2:]))  # (N, T or 1, 3 H): the compiled pass reads both
    errors, whole, run = np.empty((N, T, len(J.relations))), np.empty(T, dtype=np.int64), np.empty((N, 2), dtype=np.int64)
    last, moment_error = np.empty((N, len(J.keep))), np.empty((N, len(J.checks)))
    judging.judge(x, y, J.columns, at, J.mean, J.tolerance, J.keep, J.steps, J.end, J.checks, J.check_targets, objects, errors,
                  whole, run, last, moment_error)
    if not batch:  # one context: Python numbers from one .tolist() per array, the entries from the judgement's
        errors_at = moment_error[0].tolist()
        met = list(map(operator.le, errors_at, J.moment_tolerance_list))  # NaN: not met
        k, i = run[0].tolist()
        diverged = None if k < 0 else diverged_at(J, errors[0], at, whole, k, i)
        if on_read:
            return all(met), OnRead(final_errors, (J, last[0])), OnRead(moment_entries, (J, errors_at, met)), diverged
        return all(met), final_errors(J, last[0]), moment_entries(J, errors_at, met), diverged
    met = moment_error <= J.moment_tolerances  # NaN: not met
    ok = met.all(axis=-1)
    reasons = [None] * N if run[:, 0].max() < 0 else \
        [None if k < 0 else diverged_at(J, errors[b], at, whole, int(k), int(i)) for b, (k, i) in enumerate(run)]
    final = {"relations": list(J.keep_names), "error": last.reshape(batch + (-1,)), "tolerance": J.final_tolerance}
    found = {"relations": list(J.moment_names), "kinds": list(J.moment_kinds), "steps": J.judged_steps, "times": J.moment_times,
             "error": moment_error.reshape(batch + (-1,)), "tolerance": J.moment_tolerances,
             "met": met.reshape(batch + (-1,))}
    return ok.reshape(batch), final, found, reasons


def final_errors(J: Judgement, last) -> dict:
    """One context's final errors (relation name → {"error", "tolerance"}, metres) of the relations
    agreed at the end, from their errors ``last`` (K,) at the last posture (:func:`judge`)."""
    return {name: {"error": e, "tolerance": tol} for name, e, tol in zip(J.keep_names, last.tolist(), J.final_tolerances)}


def moment_entries(J: Judgement, errors: list, met: list) -> list:
    """One context's moments (a list of dicts, :func:`judge`): the judgement's entries with each
    moment's error (metres, NaN where not come to) and whether it was met."""
    return [dict(entry, error=e, met=m) for entry, e, m in zip(J.moment_entries, errors, met)]


def missed(found) -> str | None:
    """One sentence of the moments a reproduction missed (the list of :func:`judge`), None when
    it met them all: e.g. "missed the grasp at step 46 (0.46 s): hand r_hand from the object
    19.8 mm off (tolerance 10.0 mm)"."""
    parts = []
    for m in found:
        if m["met"]:
            continue
        what = f"the {m['kind']} at step {m['step']} ({m['time']:.2f} s)"
        if m["error"] != m["error"]:  # NaN: not come to
            parts.append(f"{what}: not come to")
        else:
            parts.append(f"{what}: {m['relation']} {1e3 * m['error']:.1f} mm off (tolerance {1e3 * m['tolerance']:.1f} mm)")
    return None if not parts else "missed " + "; ".join(parts)


def diverged_at(J: Judgement, errors, steps, whole, k: int, i: int) -> str:
    """The sentence of a divergence: the watched relation J.keep[k]'s errors (T', R) grew over
    J.steps whole steps in a row while outside its tolerance, up to the posture whole[i + 1]
    (``steps`` (T',) the skill step of each posture; :func:`pbdqp.control.kernels.judging.judge`)."""
    r = int(J.keep[k])
    first, end = int(whole[i + 1 - J.steps]), int(whole[i + 1])
    return (f"{J.relations[r].name} moved away from its learned relation for {J.steps} steps in a row (steps "
            f"{int(steps[first])}–{int(steps[end])}: {1e3 * errors[first, r]:.1f} → {1e3 * errors[end, r]:.1f} mm, "
            f"tolerance {1e3 * J.tolerance[int(steps[end]), r]:.1f} mm)")


def motion_bounds(constraints, robot) -> tuple:
    """(speed (n_joints,) rad/s, speed-up (n_joints,) rad/s²): the tightest of the step bounds
    (``step_bounds``) and acceleration bounds (``acceleration_bounds``) of ``constraints``, inf where
    none bounds a joint (the same numbers as the compiled kernel's ``vel`` and ``acc``)."""
    vel, acc = np.full(robot.n_joints, np.inf), np.full(robot.n_joints, np.inf)
    for c in constraints:
        bound = c.step_bounds(robot)
        if bound is not None:
            vel = np.minimum(vel, bound)
        speed_up = c.acceleration_bounds(robot)
        if speed_up is not None:
            acc = np.minimum(acc, speed_up)
    return vel, acc


def limited_steps(theta, t, constraints=None, robot=None, bounds=None) -> tuple:
    """(steps (..., T − 1) bool, seconds (...)): which steps moved some joint at a speed bound or
    sped it up at an acceleration bound (from rest) of ``constraints`` (or of ``bounds``, their
    :func:`motion_bounds`) — the steps the limits shaped, e.g. while a start posture away from the
    learned one is joined (:func:`pbdqp.control.kernels.judging.limited`) — and their time. θ (...,
    T, n_joints) radians, t (T,) seconds. A joint is at a bound of several constraints exactly when
    it is at the tightest of them, so the tightest are tested."""
    vel, acc = motion_bounds(constraints, robot) if bounds is None else bounds
    theta, t = np.asarray(theta, float), np.asarray(t, float)
    if t.shape != theta.shape[-2:-1]:  # the compiled pass reads t at every posture
        raise ValueError(f"limited_steps takes one time per posture: θ has {theta.shape[-2]} postures, t has shape {t.shape}")
    batch = theta.shape[:-2]
    B = math.prod(batch) if batch else 1
    out, seconds = np.empty((B, theta.shape[-2] - 1), bool), np.empty(B)
    judging.limited(kernel_array(theta.reshape((-1,) + theta.shape[-2:]) if batch else theta[None]), kernel_array(t),
                    kernel_array(vel, float), kernel_array(acc, float), out, seconds)
    return (out.reshape(batch + out.shape[-1:]), seconds.reshape(batch)) if batch else (out[0], seconds[0])

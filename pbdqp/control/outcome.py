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
- **Reached** (:func:`judged`, :func:`judge`): each hand's position in the world (x) and seen
  from every frame (y, eq. 1) is a *relation*. The relations the demonstrations agree on at the
  end — 3 σ_T ≤ :data:`pbdqp.control.agreement.AGREEMENT` (2 cm), σ_T the largest standard
  deviation of the demonstrations' own values at the last step: the end of a reach, a placement —
  are the reproduction's target; each is met when its final value is within
  :data:`REACH_TOLERANCE` (1 cm) + 3 σ_T of the demonstrations' mean there. ``reached`` is True
  when every one of them is met (and when there is none). Relations the demonstrations vary at the
  end (the hand in the world when the object moves) are not judged: they follow the context.
  A skill that kept no demonstrations is judged on its learned means and covariances instead.
- **Divergence** (:func:`judge`, :func:`diverged_at`): one of those target relations whose error to its step's
  learned mean r̂_j = A ξ̂_j + v̄ (GMR), while outside its tolerance (1 cm + 3 σ_j, σ_j of the
  learned covariance A Σ̂_j Aᵀ), grows at every step for
  :func:`divergence_steps` steps in a row (a tenth of the skill, at least 10) is flagged, with the
  relation, the steps and the errors: the reproduction is off and moving further away.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.compiled import kernel_array
from ..learning.frames import OBJECT
from .agreement import AGREEMENT, demonstrated_spread, demonstrated_values, relation_rows
from .kernels import judging
from .metric import targets

#: Metres: a relation is met at the end within this, plus 3 standard deviations.
REACH_TOLERANCE = 0.01
#: Standard deviations added to REACH_TOLERANCE.
SIGMAS = 3.0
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


def relations(skill, hand_names) -> list[Relation]:
    """The hand relations of a skill (:func:`pbdqp.control.agreement.relation_rows`): every hand's
    position in the world (x), then seen from every frame (y: the object, then the skill's other
    task frames); orientation coordinates are not relations (they have no metres)."""
    frames, n_x = skill.frames or [OBJECT], skill.n_x
    return [Relation(f"hand {hand_names[k]} " + ("in the world" if var == "x" else f"from the {frames[start // n_x]}"),
                     var, start) for var, start, k in relation_rows(skill)]


def learned_relations(tg, rels):
    """(mean (T, R, 3), sigma (T, R)) of the relations: the learned mean r̂ = A ξ̂ + v̄ and the largest
    standard deviation of A Σ̂ Aᵀ at every step (cached on the targets)."""
    cache = tg.__dict__.setdefault("_relations", {})
    key = tuple(rels)
    if key not in cache:
        T = tg.T
        mean, sigma = np.empty((T, len(rels), 3)), np.empty((T, len(rels)))
        covariances = {v: np.linalg.inv(tg.W[v]) if tg.W[v].shape[-1] else tg.W[v] for v in ("x", "y")}
        for r, rel in enumerate(rels):
            A = tg.A[rel.variable][rel.rows]
            mean[:, r] = tg.xi_hat[rel.variable] @ A.T + tg.mean[rel.variable][rel.rows]
            cov = A @ covariances[rel.variable] @ A.T
            sigma[:, r] = np.sqrt(np.maximum(np.linalg.eigvalsh(cov)[:, -1], 0.0))
        cache[key] = (mean, sigma)
    return cache[key]


def judged(skill, tg, rels):
    """(indices, tolerances): the relations the demonstrations agree on at the skill's end
    (:func:`pbdqp.control.agreement.agreed_at_end`; without demonstrations kept, those whose
    learned 3 σ_T ≤ AGREEMENT) and their tolerance at the last step, REACH_TOLERANCE + 3 σ_T (the
    demonstrations' σ; the learned one without them), metres."""
    spread = demonstrated_spread(skill)
    if spread is None:
        sigma = learned_relations(tg, rels)[1][-1]
    else:
        sigma = spread[1][-1]
    keep = np.flatnonzero(SIGMAS * sigma <= AGREEMENT)
    return keep, REACH_TOLERANCE + SIGMAS * sigma[keep]


def divergence_steps(T: int) -> int:
    """Steps in a row of growing error that count as divergence: a tenth of the skill, at least 10."""
    return max(10, T // 10)


def _outside_box(points, box):
    """(outside (B,), spread): the distance (B,) of points (B, 3) to the axis-aligned ``box``
    (lo (3,), hi (3,)), and the box's largest extent (floored at MIN_SPREAD)."""
    lo, hi = box
    gap = points - np.clip(points, lo, hi)
    return np.sqrt((gap * gap).sum(axis=-1)), max(float((hi - lo).max()), MIN_SPREAD)


def demonstrated_boxes(skill) -> dict | None:
    """The boxes a context is compared with, made once per skill from its demonstrations (None
    without them): "one point" (the demonstrations gave one object point for every hand), "object"
    a list per hand of (lo (3,), hi (3,)) of the demonstrated object points, "frames" name → the box
    of that frame's demonstrated origins, "starts" (lo (n,), hi (n,)) of the demonstrated start postures."""
    demos = skill.demos
    if demos is None:
        return None
    if "_demonstrated_boxes" not in skill.__dict__:
        objects = np.asarray(demos.objects, float)
        n_hands = objects.shape[1] // 3
        points = [objects[:, 3 * k:3 * k + 3] for k in range(n_hands)]
        starts = np.asarray(demos.theta, float)[:, 0]
        skill.__dict__["_demonstrated_boxes"] = {
            "one point": all(np.array_equal(p, points[0]) for p in points),
            "object": [(p.min(axis=0), p.max(axis=0)) for p in points],
            "frames": {name: (T[:, :3, 3].min(axis=0), T[:, :3, 3].max(axis=0)) for name, T in demos.frames.items()},
            "starts": (starts.min(axis=0), starts.max(axis=0))}
    return skill.__dict__["_demonstrated_boxes"]


def extrapolation(skill, o, frames=None, theta0=None, joint_names=None, hand_names=None):
    """What of B contexts lies outside the demonstrated ones, per context: a list (B,) of dicts
    name → {"outside": distance (m; rad for the start posture), "spread": the demonstrated extent,
    "times": outside / spread, ...} ({} inside), or None when the skill kept no demonstrations.

    Parameters
    ----------
    skill : Skill
    o : (B, 3 n_hands) the object's point for each hand, metres
    frames : dict name → (B, 4, 4), the task frames' poses ({} or None for the paper's skill)
    theta0 : (n_joints,) a given start posture, radians, or None (the learned one)
    joint_names, hand_names : the robot's, for the messages
    """
    boxes = demonstrated_boxes(skill)
    if boxes is None:
        return None
    o = np.atleast_2d(np.asarray(o, float))
    B, n_hands = o.shape[0], o.shape[1] // 3
    hand_names = hand_names or [str(k) for k in range(n_hands)]
    out = [{} for _ in range(B)]
    one_point = boxes["one point"] and (n_hands == 1 or all(np.array_equal(o[:, 3 * k:3 * k + 3], o[:, :3]) for k in range(n_hands)))
    for k in range(1 if one_point else n_hands):  # the paper's one point for every hand is said once
        outside, spread = _outside_box(o[:, 3 * k:3 * k + 3], boxes["object"][k])
        for b in np.flatnonzero(outside > OUTSIDE_MARGIN):
            out[b]["object" if one_point else f"object (hand {hand_names[k]})"] = {"outside": float(outside[b]), "spread": spread,
                                                       "times": float(outside[b]) / spread, "unit": "m"}
    for name, poses in (frames or {}).items():
        if name == OBJECT or name not in boxes["frames"]:
            continue
        outside, spread = _outside_box(np.asarray(poses, float)[:, :3, 3], boxes["frames"][name])
        for b in np.flatnonzero(outside > OUTSIDE_MARGIN):
            out[b][f"frame {name}"] = {"outside": float(outside[b]), "spread": spread, "times": float(outside[b]) / spread,
                                       "unit": "m"}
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
    ``max_precision`` (:func:`judgement`): the relations, their columns in [x, y] (3 R,), their
    learned means (T, R, 3) (:func:`learned_relations`) and tolerances REACH_TOLERANCE + SIGMAS σ (T, R) at every step, the
    judged relations ``keep`` (K,) with their final tolerances (K,) (:func:`judged`), the
    demonstrations' mean end value of each (K, 3) (NaN: no demonstrations kept) and the steps in a
    row that count as divergence (:func:`divergence_steps`)."""

    relations: list
    columns: np.ndarray
    mean: np.ndarray
    tolerance: np.ndarray
    keep: np.ndarray
    final_tolerance: np.ndarray
    end: np.ndarray
    steps: int


def judgement(skill, hand_names, max_precision) -> Judgement:
    """The :class:`Judgement` of a skill (kept with the skill per hand names and max_precision)."""
    cache = skill.__dict__.setdefault("_judgements", {})
    key = (tuple(hand_names), float(max_precision))
    if key not in cache:
        tg = targets(skill, max_precision)
        rels = relations(skill, hand_names)
        keep, final_tolerance = judged(skill, tg, rels)
        mean, sigma = learned_relations(tg, rels)
        columns = np.array([rel.start + (0 if rel.variable == "x" else skill.n_x) + c for rel in rels for c in range(3)], int)
        values = demonstrated_values(skill)
        end = np.full((len(keep), 3), np.nan)  # NaN: not known (no demonstrations kept)
        if values is not None:
            for k, r in enumerate(keep):
                end[k] = values[rels[r].variable][:, -1, rels[r].rows].mean(axis=0)
        cache[key] = Judgement(rels, columns, kernel_array(mean), kernel_array(REACH_TOLERANCE + SIGMAS * sigma),
                               kernel_array(keep, np.int64), final_tolerance, end, divergence_steps(skill.T))
    return cache[key]


def judge(skill, hand_names, x, y, max_precision, steps=None) -> tuple:
    """(reached, final errors, divergence) of reproductions x (..., T', n_x), y (..., T', n_x · P)
    (y in the frames' axes, as :attr:`Reproduction.y`) at the skill's ``steps`` (T',) (default
    0 … T' − 1): reached (...) bool, final errors (one context: relation name → {"error": m,
    "tolerance": m}; a batch: {"relations": names, "error": (B, R'), "tolerance": (R',)}), the
    divergence reason (one context: str or None; a batch: a list), on the relations the
    demonstrations agree on at the end (the final ones against the demonstrated end, where it is
    known). What depends on the skill alone is its :func:`judgement`, made once; the errors and the
    runs of growing error are found in one compiled pass (:mod:`pbdqp.control.kernels.judging`)."""
    J = judgement(skill, hand_names, max_precision)
    x, y = np.asarray(x, float), np.asarray(y, float)
    batch = x.shape[:-2]
    values = np.concatenate([x, y], axis=-1)[..., J.columns].reshape((-1, x.shape[-2], len(J.relations), 3))
    at = slice(0, x.shape[-2]) if steps is None else np.asarray(steps, int)
    mean, tolerance = kernel_array(J.mean[at]), kernel_array(J.tolerance[at])
    N, T, R = values.shape[:3]
    errors, last, run = np.empty((N, T, R)), np.empty((N, R)), np.empty((N, 2), dtype=np.int64)
    judging.relation_errors(values, mean, J.keep, J.end, J.steps, tolerance, errors, last, run)
    ok = np.all(last[:, J.keep] <= J.final_tolerance, axis=-1)
    reasons = [None if k < 0 else diverged_at(J.relations[J.keep[k]], errors[b, :, J.keep[k]], tolerance[:, J.keep[k]],
                                              j, J.steps) for b, (k, j) in enumerate(run)]
    if not batch:
        final = {J.relations[r].name: {"error": float(last[0, r]), "tolerance": float(tol)} for r, tol in zip(J.keep, J.final_tolerance)}
        return bool(ok[0]), final, reasons[0]
    return ok.reshape(batch), {"relations": [J.relations[r].name for r in J.keep], "error": last[:, J.keep].reshape(batch + (-1,)),
                               "tolerance": J.final_tolerance}, reasons


def diverged_at(rel, errors, tolerance, j, steps) -> str:
    """The sentence of a divergence: relation ``rel``'s errors (T',) grew at the ``steps`` steps up
    to j + 1 while outside its tolerance (T',)."""
    start = j + 1 - steps
    return (f"{rel.name} moved away from its learned relation for {steps} steps in a row (steps "
            f"{start}–{j + 1}: {1e3 * errors[start]:.1f} → {1e3 * errors[j + 1]:.1f} mm, "
            f"tolerance {1e3 * tolerance[j + 1]:.1f} mm)")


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


def limited_steps(theta, t, constraints=None, robot=None, bounds=None) -> np.ndarray:
    """Which steps (..., T − 1) bool moved some joint at a speed bound or sped it up at an
    acceleration bound (from rest) of ``constraints`` (or of ``bounds``, their
    :func:`motion_bounds`): the steps the limits shaped, e.g. while a start posture away from the
    learned one is joined (:func:`pbdqp.control.kernels.judging.limited`). θ (..., T, n_joints)
    radians, t (T,) seconds. A joint is at a bound of several constraints exactly when it is at the
    tightest of them, so the tightest are tested."""
    vel, acc = motion_bounds(constraints, robot) if bounds is None else bounds
    theta = np.asarray(theta, float)
    out = np.empty(theta.shape[:-2] + (theta.shape[-2] - 1,), bool)
    judging.limited(kernel_array(theta.reshape((-1,) + theta.shape[-2:])), kernel_array(np.diff(np.asarray(t, float))),
                    kernel_array(vel, float), kernel_array(acc, float), out.reshape((-1, out.shape[-1])))
    return out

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
- **Reached** (:func:`judged`, :func:`reached`): each hand's position in the world (x) and seen
  from every frame (y, eq. 1) is a *relation*. The relations the demonstrations agree on at the
  end — 3 σ_T ≤ :data:`pbdqp.control.agreement.AGREEMENT` (2 cm), σ_T the largest standard
  deviation of the demonstrations' own values at the last step: the end of a reach, a placement —
  are the reproduction's target; each is met when its final value is within
  :data:`REACH_TOLERANCE` (1 cm) + 3 σ_T of the demonstrations' mean there. ``reached`` is True
  when every one of them is met (and when there is none). Relations the demonstrations vary at the
  end (the hand in the world when the object moves) are not judged: they follow the context.
  A skill that kept no demonstrations is judged on its learned means and covariances instead.
- **Divergence** (:func:`divergence`): one of those target relations whose error to its step's
  learned mean r̂_j = A ξ̂_j + v̄ (GMR), while outside its tolerance (1 cm + 3 σ_j, σ_j of the
  learned covariance A Σ̂_j Aᵀ), grows at every step for
  :func:`divergence_steps` steps in a row (a tenth of the skill, at least 10) is flagged, with the
  relation, the steps and the errors: the reproduction is off and moving further away.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..learning.frames import OBJECT
from .agreement import AGREEMENT, demonstrated_spread, demonstrated_values, relation_rows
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


def relation_errors(tg, rels, x, y, steps=None):
    """Errors ‖r − r̂_j‖ (..., T', R), metres, of the hands x (..., T', n_x) and their views y
    (..., T', n_x · P) (in the axes of ``tg``) against the learned means at ``steps`` (T',) (default
    the first T' steps), and the tolerances there (T', R): REACH_TOLERANCE + SIGMAS σ_j."""
    mean, sigma = learned_relations(tg, rels)
    x, y = np.asarray(x, float), np.asarray(y, float)
    steps = np.arange(x.shape[-2]) if steps is None else np.asarray(steps, int)
    values = np.stack([(x if rel.variable == "x" else y)[..., rel.rows] for rel in rels], axis=-2)
    errors = np.linalg.norm(values - mean[steps], axis=-1)
    return errors, REACH_TOLERANCE + SIGMAS * sigma[steps]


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


def reached(errors, keep, final_tolerance):
    """Whether every relation ``keep`` is within its tolerance ``final_tolerance`` (len(keep),) at
    the last of ``errors`` (..., T', R): (...) bool."""
    return np.all(errors[..., -1, keep] <= final_tolerance, axis=-1)


def final_errors(errors, rels, keep, final_tolerance) -> dict:
    """name → {"error": m, "tolerance": m} of the relations ``keep`` at the last step (one context)."""
    return {rels[r].name: {"error": float(errors[-1, r]), "tolerance": float(tol)} for r, tol in zip(keep, final_tolerance)}


def divergence_steps(T: int) -> int:
    """Steps in a row of growing error that count as divergence: a tenth of the skill, at least 10."""
    return max(10, T // 10)


def divergence(errors, tolerance, rels, keep, steps: int) -> str | None:
    """The reason a run diverged, or None: a relation of ``keep`` whose error (T', R), already outside
    its tolerance (T', R), grew at each of ``steps`` steps in a row (the first such run)."""
    errors = np.asarray(errors, float)
    if errors.shape[0] <= steps:
        return None
    growing = np.diff(errors, axis=0) > 1e-9  # (T' − 1, R): the error grew from step j to j + 1
    for r in keep:
        rel = rels[r]
        run = 0
        for j in range(growing.shape[0]):
            run = run + 1 if growing[j, r] and errors[j, r] > tolerance[j, r] else 0
            if run >= steps:
                start = j + 1 - run
                return (f"{rel.name} moved away from its learned relation for {run} steps in a row (steps "
                        f"{start}–{j + 1}: {1e3 * errors[start, r]:.1f} → {1e3 * errors[j + 1, r]:.1f} mm, "
                        f"tolerance {1e3 * tolerance[j + 1, r]:.1f} mm)")
    return None


def _outside_box(points, box_points):
    """(outside (B,), spread): the distance (B,) of points (B, 3) to the axis-aligned box of
    box_points (n, 3), and the box's largest extent (floored at MIN_SPREAD)."""
    lo, hi = box_points.min(axis=0), box_points.max(axis=0)
    gap = points - np.clip(points, lo, hi)
    return np.linalg.norm(gap, axis=-1), max(float((hi - lo).max()), MIN_SPREAD)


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
    demos = skill.demos
    if demos is None:
        return None
    o = np.atleast_2d(np.asarray(o, float))
    B, n_hands = o.shape[0], o.shape[1] // 3
    hand_names = hand_names or [str(k) for k in range(n_hands)]
    out = [{} for _ in range(B)]
    one_point = all(np.array_equal(a[:, 3 * k:3 * k + 3], a[:, :3]) for a in (o, demos.objects) for k in range(n_hands))
    for k in range(1 if one_point else n_hands):  # the paper's one point for every hand is said once
        outside, spread = _outside_box(o[:, 3 * k:3 * k + 3], demos.objects[:, 3 * k:3 * k + 3])
        for b in np.flatnonzero(outside > OUTSIDE_MARGIN):
            out[b]["object" if one_point else f"object (hand {hand_names[k]})"] = {"outside": float(outside[b]), "spread": spread,
                                                       "times": float(outside[b]) / spread, "unit": "m"}
    for name, poses in (frames or {}).items():
        if name == OBJECT or name not in demos.frames:
            continue
        outside, spread = _outside_box(np.asarray(poses, float)[:, :3, 3], demos.frames[name][:, :3, 3])
        for b in np.flatnonzero(outside > OUTSIDE_MARGIN):
            out[b][f"frame {name}"] = {"outside": float(outside[b]), "spread": spread, "times": float(outside[b]) / spread,
                                       "unit": "m"}
    if theta0 is not None:
        starts = demos.theta[:, 0]
        theta0 = np.asarray(theta0, float)
        gap = np.abs(theta0 - np.clip(theta0, starts.min(axis=0), starts.max(axis=0)))
        i = int(np.argmax(gap))
        if gap[i] > START_MARGIN:
            spread = max(float(np.ptp(starts[:, i])), START_MARGIN)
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


def judge(skill, hand_names, x, y, max_precision, steps=None) -> tuple:
    """(reached, final errors, divergence) of reproductions x (..., T', n_x), y (..., T', n_x · P)
    (y in the frames' axes, as :attr:`Reproduction.y`) at the skill's ``steps`` (T',) (default
    0 … T' − 1): reached (...) bool, final errors (one context: the dict of :func:`final_errors`; a
    batch: {"relations": names, "error": (B, R'), "tolerance": (R',)}), the divergence reason (one
    context: str or None; a batch: a list), on the relations the demonstrations agree on at the end."""
    tg = targets(skill, max_precision)
    rels = relations(skill, hand_names)
    keep, final_tolerance = judged(skill, tg, rels)
    errors, tolerance = relation_errors(tg, rels, x, y, steps)
    errors_end = errors.copy()  # the final relations against the demonstrated end, where it is known
    values = demonstrated_values(skill)
    if values is not None:
        x, y = np.asarray(x, float), np.asarray(y, float)
        for r in keep:
            rel = rels[r]
            end = values[rel.variable][:, -1, rel.rows].mean(axis=0)
            errors_end[..., -1, r] = np.linalg.norm((x if rel.variable == "x" else y)[..., -1, rel.rows] - end, axis=-1)
    ok = reached(errors_end, keep, final_tolerance)
    run = divergence_steps(skill.T)
    if errors.ndim == 2:
        return bool(ok), final_errors(errors_end, rels, keep, final_tolerance), divergence(errors, tolerance, rels, keep, run)
    return ok, {"relations": [rels[r].name for r in keep], "error": errors_end[:, -1, keep], "tolerance": final_tolerance}, \
        [divergence(e, tolerance, rels, keep, run) for e in errors]


def limited_steps(theta, t, constraints, robot) -> np.ndarray:
    """Which steps (..., T − 1) bool moved some joint at a speed bound (``step_bounds``) or
    speeding up at an acceleration bound (``acceleration_bounds``, from rest) of ``constraints``:
    the steps the limits shaped, e.g. while a start posture away from the learned one is joined.
    θ (..., T, n_joints) radians, t (T,) seconds."""
    theta = np.asarray(theta, float)
    dt = np.diff(np.asarray(t, float))
    v = np.diff(theta, axis=-2) / dt[:, None]
    out = np.zeros(v.shape[:-1], bool)
    for c in constraints:
        bound = c.step_bounds(robot)
        if bound is not None:
            out |= np.any(np.abs(v) >= bound * (1 - 1e-6), axis=-1)
        speed_up = c.acceleration_bounds(robot)
        if speed_up is not None:
            prev = np.concatenate([np.zeros_like(v[..., :1, :]), v[..., :-1, :]], axis=-2)
            a = speed_up * dt[:, None]
            faster = np.abs(v) > np.abs(prev) + 1e-12
            out |= np.any(faster & (np.abs(v - prev) >= a * (1 - 1e-6)), axis=-1)
    return out

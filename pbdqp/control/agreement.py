"""What the demonstrations agree on at the end of a skill, and the controller weights that meet it.

The GMR of a relation (a hand seen in the world, x, or from a frame, y) smooths its covariance over
each Gaussian's time window: at the end of a reach every demonstration ends on its target (the
hand–target vector is zero in all of them), yet the learned Σ̂ there is a few millimetres wide,
because the same Gaussian also covers the last centimetres of the approach. With W = Σ̂⁻¹ the
greedy controller then trades millimetres of the target for the other tasks (the joint posture,
the hand in the world), and misses held-out targets by several millimetres.

The rule here: over the last :data:`END_STEPS` steps (a twentieth of the skill, at least 5), every
relation the demonstrations agree on — 3 σ ≤ :data:`AGREEMENT` (2 cm), σ the largest standard
deviation of the demonstrations' own values at that step — takes the demonstrations' own
covariance there, plus (:data:`FLOOR` = 1 mm)² so that the weight stays finite, in place of the
learned one (its cross-covariances with the other coordinates are dropped); the other relations
and the joint angles keep theirs. The controller's weights (:func:`agreed_targets`) are W = Σ⁻¹ of
that; the metric H of eq. 12 that a reproduction reports stays the paper's (:func:`pbdqp.control.metric.targets`).
A skill that kept no demonstrations (``skill.demos`` None) keeps the learned weights.
"""

from __future__ import annotations

import numpy as np

from ..learning.frames import OBJECT
from .metric import MAX_PRECISION, Targets, precision, targets

#: Metres: a relation whose demonstrations' 3 σ at a step is at most this is one they agree on there.
AGREEMENT = 0.02
#: Metres: the standard deviation added to the demonstrations' own (the weight stays finite).
FLOOR = 0.001


def end_steps(T: int) -> int:
    """The steps at the end of a skill of T steps where the rule applies: T // 20, at least 5 (at most T)."""
    return min(T, max(5, T // 20))


def relation_rows(skill) -> list[tuple[str, int, int]]:
    """(variable, start row, hand index) of every relation of a skill: each hand's position in x,
    then each hand seen from each frame in y (one block of n_x rows per frame)."""
    n_x, n_hands = skill.n_x, skill.n_hands
    rows = [("x", 3 * k, k) for k in range(n_hands)]
    for f in range(len(skill.frames or [OBJECT])):
        rows += [("y", f * n_x + 3 * k, k) for k in range(n_hands)]
    return rows


def demonstrated_values(skill) -> dict | None:
    """The demonstrations' x (n, T, n_x) and y (n, T, n_x · P, the frames' views stacked in the
    skill's frame order), or None when the skill kept no demonstrations."""
    demos = skill.demos
    if demos is None:
        return None
    cache = skill.__dict__
    if "_demonstrated_values" not in cache:  # made once per skill: every reproduction's outcome asks
        views = demos.frame_views()
        cache["_demonstrated_values"] = {"x": np.asarray(demos.x, float),
                                         "y": np.concatenate([views[name] for name in skill.frame_models], axis=-1)}
    return cache["_demonstrated_values"]


def demonstrated_spread(skill):
    """(covariances (W, R, 3, 3), sigma (W, R)) of the demonstrations' values of every relation
    (:func:`relation_rows`) over the last W = :func:`end_steps` steps, or None without demonstrations
    (made once per skill and kept with it)."""
    if "_demonstrated_spread" in skill.__dict__:
        return skill.__dict__["_demonstrated_spread"]
    values = demonstrated_values(skill)
    if values is None:
        return None
    window = range(skill.T - end_steps(skill.T), skill.T)
    rows = relation_rows(skill)
    cov = np.empty((len(window), len(rows), 3, 3))
    for w, j in enumerate(window):
        for r, (var, start, _) in enumerate(rows):
            v = values[var][:, j, start:start + 3]
            d = v - v.mean(axis=0)
            cov[w, r] = d.T @ d / max(len(v) - 1, 1)
    sigma = np.sqrt(np.maximum(np.linalg.eigvalsh(cov)[..., -1], 0.0))
    skill.__dict__["_demonstrated_spread"] = (cov, sigma)  # made once per skill
    return cov, sigma


def agreed_at_end(skill) -> np.ndarray | None:
    """(R,) bool: the relations the demonstrations agree on at the skill's last step (3 σ ≤
    AGREEMENT), or None without demonstrations."""
    spread = demonstrated_spread(skill)
    return None if spread is None else 3.0 * spread[1][-1] <= AGREEMENT


def agreed_targets(skill, max_precision: float = MAX_PRECISION) -> Targets:
    """The controller's targets: :func:`pbdqp.control.metric.targets` with the weights of the
    agreed relations over the last steps taken from the demonstrations (module docstring); the
    same object as ``targets(skill)`` when nothing changes. Cached on the skill."""
    cache = skill.__dict__.setdefault("_agreed_targets", {})
    if max_precision in cache:
        return cache[max_precision]
    tg = targets(skill, max_precision)
    spread = demonstrated_spread(skill)
    if spread is None:
        cache[max_precision] = tg
        return tg
    cov, sigma = spread
    W = {"theta": tg.W["theta"], "x": tg.W["x"].copy(), "y": tg.W["y"].copy()}
    rows = relation_rows(skill)
    first = skill.T - end_steps(skill.T)
    changed = False
    for w in range(cov.shape[0]):
        j = first + w
        for var in ("x", "y"):
            picked = [r for r, (v, _, _) in enumerate(rows) if v == var and 3.0 * sigma[w, r] <= AGREEMENT]
            if not picked or tg.W[var].shape[-1] == 0:
                continue
            A = tg.A[var]
            full = A @ np.linalg.inv(tg.W[var][j]) @ A.T  # the learned covariance in the relation's coordinates
            for r in picked:
                block = slice(rows[r][1], rows[r][1] + 3)
                full[block, :] = 0.0
                full[:, block] = 0.0
                full[block, block] = cov[w, r] + FLOOR ** 2 * np.eye(3)
            W[var][j] = precision(A.T @ full @ A, max_precision)
            changed = True
    out = tg if not changed else Targets(tg.xi_hat, W, tg.A, tg.mean, tg.Az, tg.max_precision, tg.n_frames, tg.rotations)
    cache[max_precision] = out
    return out

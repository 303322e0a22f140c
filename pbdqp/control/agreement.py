"""What the demonstrations agree on, when: the moments of agreement of a skill, and the controller's
targets that meet them.

The GMR of a relation (a hand seen in the world, x, or from a frame, y) smooths its mean and
covariance over each Gaussian's time window: where every demonstration passes through one point —
the hand on the object when the gripper closes, the release, a via-point, the end of a reach — the
learned Σ̂ there is millimetres to centimetres wide, and its mean can lie off the point (aligned
demonstrations close over a few steps: 13 mm on Baxter's grasp). With W = Σ̂⁻¹ the greedy controller
then trades that point for the other tasks (the joint posture, the hand in the world).

**Moments** (:func:`moments`), found from the demonstrations themselves (``skill.demos``: their
values at each of the skill's T aligned steps, and their gripper signals). With σ_r(j) the largest
standard deviation of the demonstrations' values of relation r at step j, M =
:func:`moment_steps` (T // 20, at least 5) and "agreed" meaning 3 σ ≤ :data:`AGREEMENT` (2 cm):

- ``grasp`` / ``release`` (:func:`gripper_moments`): at every switch c of a hand's learned command
  (:meth:`Skill.hand_commands`), each demonstration's value of that hand's relations at its own
  switch of the same kind nearest to c (within 2 M steps; every demonstration must have one); a
  moment at step c where those values agree (their mean the target, their covariance its spread);
- ``via-point`` (:func:`narrowest`): a step where σ_r is the strict minimum over the M steps
  before and at most the M after, agreed, and after which σ_r clearly widens again before the next
  such step (above 2 σ + :data:`FLOOR`; otherwise the two are one hold and the later counts);
- ``end``: the last step, for every relation agreed there.

**Targets** (:func:`agreed_targets`): over a moment's window — the M − 1 steps either side of it,
within the skill, where its relation is agreed (a grasp's or release's: all of them) — the
relation takes the demonstrations' own covariance plus (:data:`FLOOR` = 1 mm)² (a grasp's or
release's: that of the values at their own switches) in place of the learned one, its
cross-covariances with the other coordinates dropped, and the controller aims at the
demonstrations' own mean at that step (at the switch itself: the mean of the values at their own
switches) instead of the GMR's; where windows overlap, the tightest covariance wins. The
controller's weights are W = Σ⁻¹ of that and its ξ̂ the one its step tracks
(:attr:`pbdqp.qp.lagrange.StepWeights.xi_hat`); the metric H of eq. 12 that a reproduction reports
stays the paper's (:func:`pbdqp.control.metric.targets`). The end's window is the last M steps,
the rule's first form.

A skill that kept no demonstrations (``skill.demos`` None) keeps the learned targets; its moments
(the via-points and the end) are found by the same rule from the learned means and covariances
(A Σ̂ Aᵀ, the GMR's σ), for the outcome's judgement (:mod:`pbdqp.control.outcome`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..learning.frames import OBJECT
from .metric import MAX_PRECISION, Targets, precision, targets

#: Metres: a relation whose demonstrations' 3 σ at a step is at most this is one they agree on there.
AGREEMENT = 0.02
#: Metres: the standard deviation added to the demonstrations' own (the weight stays finite).
FLOOR = 0.001
#: Standard deviations of "3 σ".
SIGMAS = 3.0


def moment_steps(T: int) -> int:
    """M, the half-width of a moment (steps): T // 20, at least 5 (at most T)."""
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
    skill's frame order), or None when the skill kept no demonstrations (:attr:`Agreement.values`)."""
    return agreement(skill, targets(skill)).values


def _demonstrated_values(skill) -> dict | None:
    demos = skill.demos
    if demos is None:
        return None
    views = demos.frame_views()
    return {"x": np.asarray(demos.x, float), "y": np.concatenate([views[name] for name in skill.frame_models], axis=-1)}


def largest_sigma(cov) -> np.ndarray:
    """The largest standard deviation (...) of covariances (..., 3, 3)."""
    return np.sqrt(np.maximum(np.linalg.eigvalsh(cov)[..., -1], 0.0))


def demonstrated_spread(skill):
    """(mean (T, R, 3), covariances (T, R, 3, 3), sigma (T, R)) of the demonstrations' values of
    every relation (:func:`relation_rows`) at every step, or None without demonstrations
    (:attr:`Agreement.spread`)."""
    return agreement(skill, targets(skill)).spread


def _demonstrated_spread(values, rows):
    if values is None:
        return None
    v = np.stack([values[var][:, :, start:start + 3] for var, start, _ in rows], axis=2)  # (n, T, R, 3)
    mean = v.mean(axis=0)
    d = v - mean
    cov = np.einsum("ntrc,ntrd->trcd", d, d) / max(len(v) - 1, 1)
    return mean, cov, largest_sigma(cov)


def learned_spread(tg: Targets, rows):
    """(mean (T, R, 3), sigma (T, R)) of every relation ``rows`` (:func:`relation_rows`) as learned:
    r̂ = A ξ̂ + v̄ (GMR) and the largest standard deviation of A Σ̂ Aᵀ at every step."""
    mean, sigma = np.empty((tg.T, len(rows), 3)), np.empty((tg.T, len(rows)))
    covariances = {v: np.linalg.inv(tg.W[v]) if tg.W[v].shape[-1] else tg.W[v] for v in ("x", "y")}
    for r, (var, start, _) in enumerate(rows):
        A = tg.A[var][start:start + 3]
        mean[:, r] = tg.xi_hat[var] @ A.T + tg.mean[var][start:start + 3]
        sigma[:, r] = largest_sigma(A @ covariances[var] @ A.T)
    return mean, sigma


@dataclass(frozen=True)
class Moment:
    """One moment of agreement: relation ``relation`` (index into :func:`relation_rows`) at step
    ``step`` (a ``kind`` of "grasp", "release", "via-point" or "end"), where the demonstrations'
    mean is ``target`` (3,) metres with covariance ``cov`` (3, 3) m² (None: a skill without
    demonstrations) and largest standard deviation ``sigma`` metres; its weights apply at
    ``window`` (steps)."""

    relation: int
    step: int
    kind: str
    target: np.ndarray
    sigma: float
    window: tuple
    cov: np.ndarray | None = None


def narrowest(sigma: np.ndarray, M: int) -> list[int]:
    """The steps (of T) where ``sigma`` (T,) is the strict minimum over the M steps before and at
    most the M after, and between which and the next such step (or the end) it clearly widens
    again (above 2 σ + :data:`FLOOR`: otherwise the two are one hold, the later counts); and the
    last step."""
    T = len(sigma)
    found = [j for j in range(T) if (j == 0 or sigma[j] < sigma[max(0, j - M):j].min())
             and sigma[j] <= sigma[j:j + M + 1].min()]
    if T - 1 not in found:
        found.append(T - 1)
    return [j for j, after in zip(found, found[1:] + [T]) if after == T or sigma[j:after].max() > 2 * sigma[j] + FLOOR]


def switches(commands: np.ndarray) -> list[tuple[int, str]]:
    """(step, "grasp" or "release") of every switch of a hand's commands (T,) in {0, 1}: the first
    step of each new command."""
    return [(int(j), "grasp" if commands[j] > 0.5 else "release") for j in np.flatnonzero(np.diff(commands) != 0) + 1]


def own_switches(demos, hand: int, c: int, kind: str, M: int) -> np.ndarray | None:
    """(n,) each demonstration's (of ``demos``) own switch of ``kind`` ("grasp" or "release") of
    ``hand`` nearest to step c (within 2 M steps), or None when some demonstration has none there."""
    at = []
    for own in np.asarray(demos.h, float)[:, :, hand] > 0.5:
        near = [j for j, k in switches(own.astype(float)) if k == kind and abs(j - c) <= 2 * M]
        if not near:
            return None
        at.append(min(near, key=lambda j: abs(j - c)))
    return np.array(at, int)


def gripper_moments(demos, commands, r: int, hand: int, values, M: int) -> list[Moment]:
    """The grasp and release moments of relation r (of ``hand``): at every switch c of the learned
    command (``commands`` (T, n_hands), :meth:`Skill.hand_commands`), each demonstration's value of
    the relation (n, T, 3) ``values`` at its own switch of that kind nearest to c (within 2 M steps);
    a moment at c where they agree (3 σ ≤ AGREEMENT)."""
    out = []
    T = len(commands)
    for c, kind in switches(commands[:, hand]):
        at = own_switches(demos, hand, c, kind, M)
        if at is None:
            continue  # not every demonstration switched there
        v = values[np.arange(len(at)), at]  # (n, 3)
        d = v - v.mean(axis=0)
        cov = d.T @ d / max(len(v) - 1, 1)
        sigma = float(largest_sigma(cov))
        if SIGMAS * sigma <= AGREEMENT:
            window = tuple(range(max(0, c - M + 1), min(T, c + M)))
            out.append(Moment(r, c, kind, v.mean(axis=0), sigma, window, cov))
    return out


@dataclass(frozen=True)
class Placement:
    """Where the demonstrations put down what a hand carried: the object's point o of hand ``hand``
    moved with the hand from the grasp at step ``grasp`` to the release at step ``release`` (the
    last step when the hand holds on to the end), seen in relation ``relation``'s frame: in the
    world (``world`` True, the relation the hand in the world) o + x(release) − x(grasp), from the
    object's own start (the hand seen from the object) y(release) − y(grasp); the demonstrations'
    mean ``target`` (3,) metres of largest standard deviation ``sigma`` metres (each demonstration
    at its own switches)."""

    relation: int
    hand: int
    grasp: int
    release: int
    target: np.ndarray
    sigma: float
    world: bool


def placements(skill) -> list[Placement]:
    """The placements the demonstrations agree on (3 σ ≤ AGREEMENT), in the world and from the
    object's start, hand by hand in time order: for every grasp of a hand's learned command, the
    object carried to the next release (or to the end), where every demonstration grasps and
    releases within 2 M steps of them; [] for a skill that kept no demonstrations or no gripper
    signals. (Seen from another task frame it is not judged.) Made once per skill.

    A moment judges each relation at one step; where the object ends is not one of them: it is
    where the hand took it, carried by the hand's motion since, o + x(release) − x(grasp), so a
    grasp a few millimetres off and a release a few millimetres off can each be met while the
    object lands beyond both (the scene's evaluation moves the object with the hand in the same way,
    :func:`pbdqp.scenes.evaluate.object_path`)."""
    return agreement(skill, targets(skill)).placements


def _placements(skill, rows, values, commands) -> list[Placement]:
    demos, out = skill.demos, []
    if values is not None and demos.h is not None:
        M, T = moment_steps(skill.T), skill.T
        frames, n_x = skill.frames or [OBJECT], skill.n_x
        for r, (var, start, hand) in enumerate(rows):
            world = var == "x"
            if not world and frames[start // n_x] != OBJECT:
                continue
            own, n = values[var][:, :, start:start + 3], np.arange(demos.n)
            found = switches(commands[:, hand])
            for i, (c, kind) in enumerate(found):
                if kind != "grasp":
                    continue
                if i + 1 < len(found):  # carried to the next release
                    c_end = found[i + 1][0]
                    releases = own_switches(demos, hand, c_end, "release", M)
                else:  # held to the end
                    c_end, releases = T - 1, np.full(demos.n, T - 1)
                grasps = own_switches(demos, hand, c, "grasp", M)
                if grasps is None or releases is None:
                    continue
                v = own[n, releases] - own[n, grasps]
                if world:
                    v = v + np.asarray(demos.objects, float)[:, 3 * hand:3 * hand + 3]
                d = v - v.mean(axis=0)
                sigma = float(largest_sigma(d.T @ d / max(len(v) - 1, 1)))
                if SIGMAS * sigma <= AGREEMENT:
                    out.append(Placement(r, hand, c, c_end, v.mean(axis=0), sigma, world))
    return out


def moments(skill) -> list[Moment]:
    """The moments of agreement of a skill (module docstring), relation by relation, in time order
    within each (:attr:`Agreement.moments`)."""
    return agreement(skill, targets(skill)).moments


def _moments(skill, rows, values, spread, commands, learned) -> list[Moment]:
    if spread is None:
        mean, sigma = learned_spread(learned, rows)
        cov = None
    else:
        mean, cov, sigma = spread
    T, M = skill.T, moment_steps(skill.T)
    agreed = SIGMAS * sigma <= AGREEMENT
    out = []
    for r, (var, start, hand) in enumerate(rows):
        found = []
        if values is not None and skill.demos.h is not None:
            found += gripper_moments(skill.demos, commands, r, hand, values[var][:, :, start:start + 3], M)
        for m in narrowest(sigma[:, r], M):
            if agreed[m, r]:
                window = tuple(j for j in range(max(0, m - M + 1), min(T, m + M)) if agreed[j, r])
                found.append(Moment(r, m, "end" if m == T - 1 else "via-point", mean[m, r].copy(), float(sigma[m, r]),
                                    window, None if cov is None else cov[m, r]))
        out += sorted(found, key=lambda moment: moment.step)
    return out


@dataclass(frozen=True, eq=False)
class Agreement:
    """What the demonstrations of a skill agree on, derived once per skill (:func:`agreement`).

    Attributes
    ----------
    rows : list of (variable, start row, hand), the relations (:func:`relation_rows`)
    values : dict "x" (n, T, n_x), "y" (n, T, n_x · P) of the demonstrations, or None without them
    spread : (mean (T, R, 3), covariances (T, R, 3, 3), sigma (T, R)) of their values, or None
    moments : list of :class:`Moment`; placements : list of :class:`Placement`
    commands : (T, n_hands) the skill's learned gripper commands (:meth:`Skill.hand_commands`)
    """

    rows: list
    values: dict | None
    spread: tuple | None
    moments: list
    placements: list
    commands: np.ndarray


def agreement(skill, learned: Targets) -> Agreement:
    """The :class:`Agreement` of a skill (made anew: a skill's plan keeps it,
    :attr:`pbdqp.control.plan.SkillPlan.agreement`); ``learned``: the skill's targets at the default
    weights (:func:`pbdqp.control.metric.targets`), whose learned spread a skill without
    demonstrations finds its moments in."""
    rows, values, commands = relation_rows(skill), _demonstrated_values(skill), skill.hand_commands()
    spread = _demonstrated_spread(values, rows)
    return Agreement(rows, values, spread, _moments(skill, rows, values, spread, commands, learned),
                     _placements(skill, rows, values, commands), commands)


def agreed_at_end(skill) -> np.ndarray | None:
    """(R,) bool: the relations the demonstrations agree on at the skill's last step (3 σ ≤
    AGREEMENT), or None without demonstrations."""
    spread = demonstrated_spread(skill)
    return None if spread is None else SIGMAS * spread[2][-1] <= AGREEMENT


def agreed_targets(skill, max_precision: float = MAX_PRECISION) -> Targets:
    """The controller's targets: :func:`pbdqp.control.metric.targets` with the weights of every
    moment's relation over its window taken from the demonstrations (module docstring,
    :func:`agreed`); the same object as ``targets(skill)`` when nothing changes."""
    return agreed(targets(skill, max_precision), agreement(skill, targets(skill)))


def agreed(tg: Targets, ag: Agreement) -> Targets:
    """The targets ``tg`` (:func:`pbdqp.control.metric.targets`) with the weights of every moment of
    ``ag`` over its window taken from the demonstrations (module docstring); ``tg`` itself when
    nothing changes."""
    spread = ag.spread
    if spread is None:
        return tg
    mean, own = spread[0], spread[1]
    rows = ag.rows
    at = {}  # step → relation → (mean, covariance) of the demonstrations there (the tightest of its moments')
    for moment in ag.moments:
        for j in moment.window:
            if moment.kind in ("via-point", "end"):
                aim = (mean[j, moment.relation], own[j, moment.relation])
            else:  # a grasp or release: its own switch's spread over the window, its value at the switch
                aim = (moment.target if j == moment.step else mean[j, moment.relation], moment.cov)
            held = at.setdefault(j, {})
            if moment.relation not in held or np.trace(aim[1]) < np.trace(held[moment.relation][1]):
                held[moment.relation] = aim
    W = {"theta": tg.W["theta"], "x": tg.W["x"].copy(), "y": tg.W["y"].copy()}
    xi_hat = {"theta": tg.xi_hat["theta"], "x": tg.xi_hat["x"].copy(), "y": tg.xi_hat["y"].copy()}
    changed = False
    for j in sorted(at):
        for var in ("x", "y"):
            picked = [r for r in sorted(at[j]) if rows[r][0] == var]
            if not picked or tg.W[var].shape[-1] == 0:
                continue
            A = tg.A[var]
            full = A @ np.linalg.inv(tg.W[var][j]) @ A.T  # the learned covariance in the relation's coordinates
            value = A @ tg.xi_hat[var][j] + tg.mean[var]  # the learned value (GMR) in the relation's coordinates
            for r in picked:
                block = slice(rows[r][1], rows[r][1] + 3)
                full[block, :] = 0.0
                full[:, block] = 0.0
                full[block, block] = at[j][r][1] + FLOOR ** 2 * np.eye(3)
                value[block] = at[j][r][0]
            W[var][j] = precision(A.T @ full @ A, tg.max_precision)
            xi_hat[var][j] = A.T @ (value - tg.mean[var])
            changed = True
    return tg if not changed else Targets(xi_hat, W, tg.A, tg.mean, tg.Az, tg.max_precision, tg.n_frames, tg.rotations)

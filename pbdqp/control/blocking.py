"""Which obstacle stopped a reproduction: the honest outcome of a motion held at a distance row.

A :class:`pbdqp.qp.Collisions` constraint keeps every posture ``margin`` clear of the obstacles
(and of the robot itself), but it cannot make the arm go round: where the skill's motion points
into an obstacle, the step's distance row holds the arm at the margin and the moments after it
are missed (with the phase, the skill waits there until it gives up). Such a reproduction is
*blocked*: its first missed moment comes while a body of the robot is held at an obstacle, i.e.
one of the constraint's pairs (a held object's among them, where it is held) lies within
``margin + allowance +`` :data:`SLACK` at some posture of the :data:`WINDOW` of the skill before that
moment. :func:`blocked` names the obstacle, the pair,
and when the contact began (the start of the run of postures held at it, up to the moment), so
that ``Reproduction.missed`` says *what* stopped the arm instead of only that a moment was missed.
"""

from __future__ import annotations

import numpy as np

from ..qp.collisions import Collisions

#: metres beyond a pair's margin + allowance at which it still counts as held at the obstacle
SLACK = 0.002
#: the part of the skill (of its T steps) before a missed moment in which a contact is looked for
WINDOW = 0.1
#: metres beyond margin + allowance within which the arm is still at the obstacle when the contact's
#: beginning is looked for (an arm held at a wall slides and lifts by a few millimetres along it)
NEAR = 0.01


def blocked(moments, theta, t, phase, constraints, T: int) -> dict | None:
    """The contact that stopped a motion, or None (it met every moment, no :class:`Collisions`
    among ``constraints``, or no pair held at its margin before the first missed moment).

    Parameters
    ----------
    moments : its judged moments, a list of dicts with "met", "step" and "kind" (as
        :attr:`Reproduction.moments`)
    theta : (N, n_joints) its postures, radians; t : (N,) their clock times, seconds
    phase : (N,) the skill step each posture was aimed at (None: 0 … N − 1)
    constraints : the constraints the motion kept
    T : the skill's number of steps

    Returns
    -------
    dict with "obstacle" (its name, or "the robot itself" for a pair of its own bodies), "pair"
    (:meth:`Collisions.pair_names`, the one held closest at the last held posture), "posture" (index
    of the first posture of the run, up to the moment, in which some body stays within :data:`NEAR`
    of its margin at that obstacle, or some pair of the robot's own bodies at each other), "time"
    (s), "clearance" (m, the pair's distance at the moment's posture, the constraint's own
    geometry), "margin" (m) and "moment" (the kind of the moment missed first: grasp, release,
    via-point, end)
    """
    collisions = [c for c in constraints if isinstance(c, Collisions)]
    misses = [m for m in moments if not m["met"]]
    if not collisions or not misses:
        return None
    first = min(misses, key=lambda m: m["step"])
    phase = np.asarray(phase, float) if phase is not None else np.arange(len(theta), dtype=float)
    come = np.flatnonzero(phase >= first["step"] - 1e-9)
    at = int(come[0]) if come.size else len(theta) - 1  # never come to: where the reproduction stopped
    start = int(np.flatnonzero(phase >= phase[at] - WINDOW * (T - 1))[0])
    best = None
    for c in collisions:
        carried = c.held is not None  # a held object's pairs too, at the postures it is held at
        clear = c.clearances_along(theta[:at + 1], phase[:at + 1])  # (at + 1, pairs), the geometry the rows kept
        pairs = c.pairs(held=carried)
        held = clear <= c.margin + c.allowance + SLACK
        window = held[start:]
        if not window.any():
            continue
        last = start + int(np.flatnonzero(window.any(axis=1))[-1])  # the held posture nearest the moment
        k = int(np.argmin(np.where(held[last], clear[last], np.inf)))
        n_obstacle = len(pairs)
        if k < n_obstacle:  # held at this obstacle by any body: when the obstacle began to hold the arm
            obstacle = c.solids[pairs[k][1]].name
            same = [i for i, (_, o) in enumerate(pairs) if o == pairs[k][1]]
        else:
            obstacle, same = "the robot itself", list(range(n_obstacle, clear.shape[1]))
        touching = (clear[:, same] <= c.margin + c.allowance + NEAR).any(axis=1)
        run = last
        while run > 0 and touching[run - 1]:
            run -= 1
        name = c.pair_names(held=carried)[k]
        found = {"obstacle": obstacle, "pair": name, "posture": run, "time": float(t[run] - t[0]),
                 "clearance": float(clear[at, k] if np.isfinite(clear[at, k]) else clear[last, k]),  # a held object: its last held posture's
                 "margin": c.margin, "moment": first["kind"]}
        if best is None or found["clearance"] < best["clearance"]:
            best = found
    return best


def sentence(found: dict) -> str:
    """``found`` (:func:`blocked`) in words: e.g. "blocked by wall from 2.48 s (posture 62): panda_link7 –
    wall held at 11.0 mm (margin 10.0 mm) before the release"."""
    who = found["obstacle"] if found["obstacle"] == "the robot itself" else f"the obstacle {found['obstacle']!r}"
    return (f"blocked by {who} from {found['time']:.2f} s (posture {found['posture']}): {found['pair']} held at "
            f"{1e3 * found['clearance']:.1f} mm (margin {1e3 * found['margin']:.1f} mm) before the {found['moment']}")

"""Cross-validation of a skill on its own demonstrations, as scikit-learn's ``cross_validate`` is
for an estimator: for each fold, learn on the other demonstrations, reproduce from each held-out
demonstration's own start towards its own context (object, frames) with the default controller
(joint space, the robot's limits), and compare with what that demonstration did.

Per held-out demonstration (:class:`Fold`):

- ``end_error``: the hands' last positions against the demonstration's own (metres; the largest
  over hands);
- ``grasp_error``: where each hand is when its command closes, against where the demonstration's
  hand was when it closed (metres, the largest; None when no hand closes in either);
- ``path_distance``: the mean distance of the reproduction's hand path to the closest point of the
  demonstration's (:func:`closest_point_distance`, metres; hands averaged), beside
  :attr:`Evaluation.demonstration_distance`, the median of the same distance between every two
  demonstrations (how far the demonstrations lie from each other);
- ``fastest``: the fastest joint speed of the reproduction as a fraction of its URDF limit;
- ``extrapolation``, ``reached`` and ``missed``: the reproduction's own outcome
  (:mod:`pbdqp.control.outcome`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from tqdm.auto import tqdm

from ..control.reproduction import reproduce
from ..learning.demos import DemoSet
from ..learning.model import learn

#: the fewest demonstrations cross-validation takes (two to learn from, one held out)
MIN_DEMOS = 3


@dataclass
class Fold:
    """The outcome of one held-out demonstration (module docstring; metres)."""

    demonstration: str
    fold: int
    end_error: float
    grasp_error: float | None
    path_distance: float
    fastest: float
    reached: bool | None
    missed: str | None
    extrapolation: dict | None


@dataclass
class Evaluation:
    """Folds (one :class:`Fold` per held-out demonstration, in the demonstrations' order), the
    demonstrations' median distance among themselves (metres), and the held-out hand paths beside
    the reproductions' (lists of (T, 3 n_hands) arrays, for figures)."""

    folds: list
    demonstration_distance: float
    held_out_paths: list = field(default_factory=list, repr=False)
    reproduced_paths: list = field(default_factory=list, repr=False)

    def summary(self) -> dict:
        """Medians and maxima over the folds (metres; ``fastest`` a fraction), the number reached."""
        out = {"folds": len(self.folds), "demonstration_distance": self.demonstration_distance,
               "reached": sum(bool(f.reached) for f in self.folds)}
        for name in ("end_error", "grasp_error", "path_distance", "fastest"):
            values = [getattr(f, name) for f in self.folds if getattr(f, name) is not None]
            out[name] = {"median": float(np.median(values)), "max": float(np.max(values))} if values else None
        return out

    def to_dict(self) -> dict:
        """JSON-ready: ``folds`` (one dict per held-out demonstration) and ``summary``."""
        return {"folds": [asdict(f) for f in self.folds], "summary": self.summary()}


def closest_point_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean over the points of path a (N, 3) of the distance to the closest point of path b (M, 3),
    metres (for several hands, (N, 3 h) and (M, 3 h): averaged over the hands)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    hands = a.shape[1] // 3
    total = 0.0
    for k in range(hands):
        pa, pb = a[:, 3 * k:3 * k + 3], b[:, 3 * k:3 * k + 3]
        d = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1)
        total += float(d.min(axis=1).mean())
    return total / hands


def fold_indices(n: int, folds) -> list[np.ndarray]:
    """The held-out indices of each fold: ``"loo"`` one per demonstration; an int K ≥ 2: K contiguous
    folds of near-equal size (numpy's array_split of 0 … n − 1)."""
    if folds == "loo":
        return [np.array([k]) for k in range(n)]
    if isinstance(folds, (int, np.integer)) and not isinstance(folds, bool) and 2 <= folds <= n:
        return [np.asarray(part) for part in np.array_split(np.arange(n), int(folds))]
    raise ValueError(f"folds must be 'loo' or an integer from 2 to the number of demonstrations ({n}), got {folds!r}")


def _closing(h: np.ndarray) -> int | None:
    """The first closed step of a hand's commands (T,), or None."""
    closed = np.flatnonzero(np.asarray(h) > 0.5)
    return int(closed[0]) if closed.size else None


def evaluate(demos: DemoSet, robot, folds="loo", names=None, progress: bool = True, **learn_kwargs) -> Evaluation:
    """Cross-validate a skill on its demonstrations (module docstring).

    Parameters
    ----------
    demos : DemoSet, n ≥ 3 demonstrations
    robot : Robot, the demonstrations' (checked)
    folds : "loo" (leave one out, default) or an int K from 2 to n (K contiguous folds)
    names : n names of the demonstrations (default: the files the import kept, ``demos.meta["files"]``,
        else "demonstration k")
    progress : a tqdm bar over the folds
    learn_kwargs : passed to :func:`pbdqp.learn`

    Returns
    -------
    Evaluation
    """
    if not isinstance(demos, DemoSet):
        raise TypeError(f"demos must be a DemoSet, got {type(demos).__name__}")
    n = demos.n
    if n < MIN_DEMOS:
        raise ValueError(f"cross-validation needs at least {MIN_DEMOS} demonstrations (two to learn from, one held out), got {n}")
    demos.check_robot(robot)
    held = fold_indices(n, folds)
    if names is None:
        names = list(demos.meta.get("files", [])) if len(demos.meta.get("files", [])) == n else \
            [f"demonstration {k}" for k in range(n)]
    if len(names) != n:
        raise ValueError(f"names must give one name per demonstration ({n}), got {len(names)}")
    nx = 3 * robot.n_hands
    paths = np.asarray(demos.x, float)[:, :, :nx]
    between = [closest_point_distance(paths[i], paths[j]) for i in range(n) for j in range(n) if i != j]
    out = [None] * n
    reproduced = [None] * n
    for f, idx in enumerate(tqdm(held, desc="cross-validating", unit="fold", disable=not progress)):
        keep = np.setdiff1d(np.arange(n), idx)
        train = DemoSet(demos.t, demos.theta[keep], demos.x[keep], demos.h[keep], demos.objects[keep],
                        frames={k: v[keep] for k, v in demos.frames.items()}, meta=dict(demos.meta))
        skill = learn(train, **learn_kwargs)
        for k in idx:
            frames = {name: v[k] for name, v in demos.frames.items()} or None
            rep = reproduce(skill, robot, demos.objects[k], frames=frames, theta0=demos.theta[k, 0])
            x = rep.x[:, :nx]
            end = max(float(np.linalg.norm(x[-1, 3 * c:3 * c + 3] - paths[k, -1, 3 * c:3 * c + 3])) for c in range(robot.n_hands))
            grasps = []
            for c in range(robot.n_hands):
                mine, theirs = _closing(rep.h[:, c]), _closing(demos.h[k, :, c])
                if mine is not None and theirs is not None:
                    grasps.append(float(np.linalg.norm(x[mine, 3 * c:3 * c + 3] - paths[k, theirs, 3 * c:3 * c + 3])))
            speed = np.abs(np.diff(rep.theta, axis=0)) / np.diff(rep.t)[:, None] / robot.max_velocity
            out[k] = Fold(str(names[k]), f, end, max(grasps) if grasps else None, closest_point_distance(x, paths[k]),
                          float(speed.max()), rep.reached, rep.missed, rep.extrapolation)
            reproduced[k] = x
    return Evaluation(out, float(np.median(between)), list(paths), reproduced)

"""The scene file of an imported task: what ``pbdqp run NAME`` needs, read off the demonstrations.

- ``[robot]``: the URDF, joints, hands and a rest posture (the median start posture);
- ``[object]``: the median demonstrated object (hand 0's point), its spread (the largest
  deviation per axis) and, for several hands, each hand's median offset from hand 0's point;
- ``[goal]``: for demonstrations whose hands never close (reaching), the hand's own end relative to
  its object (``of = "hand"``: the goal error is the hand's final distance from it); otherwise
  where the object ends — in the world or relative to its start, whichever the demonstrations agree
  on better (the smaller spread of the release points);
- ``[test] positions``: the demonstrated objects; ``[map]`` a box around them.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenes.evaluate import closed_interval

#: metres: the goal tolerance written into imported scenes (grasp and goal errors ≤ 1 cm)
TOLERANCE = 0.01


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"a scene value must be finite, got {v}")
        return repr(round(v, 9))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    return "[" + ", ".join(_value(x) for x in v) + "]"


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _value(k)


def to_toml(scene: dict, comment: str = "") -> str:
    """A scene dict (values: numbers, strings, lists, one level of tables) as TOML text."""
    lines = [f"# {line}" for line in comment.splitlines()]
    tables = {k: v for k, v in scene.items() if isinstance(v, dict)}
    lines += [f"{_key(k)} = {_value(v)}" for k, v in scene.items() if k not in tables]
    for name, table in tables.items():
        lines += ["", f"[{name}]"] + [f"{_key(k)} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def goal_of(demos, hand: int) -> dict:
    """The ``[goal]`` of one hand (see the module docstring): frame, position, and whether it is
    the hand's own end (``of = "hand"``)."""
    o = demos.objects[:, 3 * hand: 3 * hand + 3]
    x = demos.x[:, :, 3 * hand: 3 * hand + 3]
    releases = []
    for k in range(demos.n):
        interval = closed_interval(demos.h[k, :, hand])
        if interval is not None:
            releases.append(x[k, interval[1]] - x[k, interval[0]] + o[k])  # where the object is let go
    if not releases:
        return {"of": "hand", "frame": "object", "position": np.median(x[:, -1] - o, axis=0).tolist()}
    releases = np.array(releases)
    rel = releases - o[: len(releases)]
    spread_world = float(np.median(np.linalg.norm(releases - np.median(releases, axis=0), axis=1)))
    spread_rel = float(np.median(np.linalg.norm(rel - np.median(rel, axis=0), axis=1)))
    if spread_rel < spread_world:
        return {"frame": "object", "position": np.median(rel, axis=0).tolist()}
    return {"frame": "world", "position": np.median(releases, axis=0).tolist()}


def imported_scene(name: str, demos, robot_table: dict, files: list) -> dict:
    """The scene dict of an imported task (see the module docstring)."""
    n_hands = demos.n_hands
    o = demos.objects.reshape(demos.n, n_hands, 3)
    centre = np.median(o[:, 0], axis=0)
    spread = np.abs(o[:, 0] - centre).max(axis=0)
    obj = {"position": centre.tolist(), "spread": spread.tolist()}
    hands = robot_table["hands"]
    if n_hands > 1:
        obj["offsets"] = {h: np.median(o[:, k] - o[:, 0], axis=0).tolist() for k, h in enumerate(hands)}
    goals = [goal_of(demos, k) for k in range(n_hands)]
    goal = dict(goals[0])
    goal["tolerance"] = TOLERANCE
    box = np.maximum(2 * spread[:2], 0.05)
    return {
        "name": name,
        "description": f"imported from {len(files)} recordings",
        "source": "recordings",
        "recordings": list(files),
        "n_demos": demos.n,
        "duration": float(demos.t[-1]),
        "keyframes": [],
        "robot": robot_table,
        "object": obj,
        "goal": goal,
        "test": {"positions": o[:, 0].tolist()},
        "map": {"x": [float(centre[0] - box[0]), float(centre[0] + box[0])],
                "y": [float(centre[1] - box[1]), float(centre[1] + box[1])], "z": float(centre[2])},
    }

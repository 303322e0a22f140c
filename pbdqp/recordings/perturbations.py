"""Recordings made wrong on purpose, to check that the importer's outlier flags catch them: one cut
short partway through its motion (an aborted attempt), one whose end is moved (a wrong target), one
played at another speed (time-stretched). Each takes a recording's times and joint positions and
returns new ones; :func:`write_like` writes them as a recording the importer reads like the others.
The fourth kind of outlier — a recording of another task mixed into a task's folder — needs no
function: it is another task's file.
"""

from __future__ import annotations

import numpy as np

from .writers import write_recording


def cut_short(robot, t, theta, onset: float, end: float, fraction: float) -> tuple:
    """(t, θ) stopped where the first hand has travelled ``fraction`` ∈ (0, 1) of its path from
    ``onset`` to ``end`` (seconds): an aborted attempt, stopped while the arm still moves that far
    from where the motion ends."""
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction must lie in (0, 1), got {fraction}")
    t = np.asarray(t, float)
    inside = (t >= onset) & (t <= end)
    x = robot.hands(np.asarray(theta, float)[inside])[:, :3]
    travelled = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))]
    stop = t[inside][int(np.searchsorted(travelled, fraction * travelled[-1]))]
    keep = t <= stop
    return t[keep], np.asarray(theta)[keep]


def time_stretched(t, theta, factor: float) -> tuple:
    """(factor · t, θ): the same motion ``factor`` times as long (2: half the speed)."""
    if not factor > 0:
        raise ValueError(f"factor must be > 0, got {factor}")
    return factor * np.asarray(t, float), theta


def end_moved(robot, t, theta, onset: float, end: float, shift, iterations: int = 50) -> tuple:
    """(t, θ') whose first hand ends ``shift`` (3,) metres from where it ended: θ' = θ + s(t) Δθ,
    s rising smoothly (minimum jerk) from 0 at ``onset`` to 1 at ``end`` (seconds), Δθ from damped
    least squares on the robot's kinematics so that the last posture puts the hand at the old end
    plus ``shift`` (as near as the joint limits allow). Returns also the shift obtained, metres."""
    from .synthetic import minimum_jerk

    theta = np.asarray(theta, float)
    last = theta[-1]
    goal = robot.hands(last)[:3] + np.asarray(shift, float)
    q = last.copy()
    for _ in range(iterations):
        err = goal - robot.hands(q)[:3]
        if np.linalg.norm(err) < 1e-4:
            break
        J = robot.jacobian(q)[:3]
        q = robot.clip(q + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err))
    s = minimum_jerk((np.asarray(t, float) - onset) / max(end - onset, 1e-9))
    moved = theta + s[:, None] * (q - last)
    return t, moved, robot.hands(q)[:3] - robot.hands(last)[:3]


def write_like(path, t, theta, robot, topic: str = "/joint_states"):
    """Write (t, θ) (θ in the robot's joint order) as a recording at ``path`` (its format from the
    suffix, :func:`~pbdqp.recordings.writers.write_recording`) on the JointState ``topic``."""
    order = np.argsort(t, kind="stable")
    return write_recording(path, np.asarray(t, float)[order] - float(np.min(t)), np.asarray(theta, float)[order],
                           list(robot.joint_names), topic=topic)

"""Cost-map throughput: a 50 × 50 map of the Chess task (2500 contexts × 100 steps).

Run: python benchmarks/maps.py

Measured in one run, medians of 5 runs after a warm-up (one run for the slow daqp rows): the batched rollout
(pbdqp.reproduce_batch) on the whole map without constraints (compiled kernel and numpy engine) and
with the robot's joint limits (the compiled dual active-set QP in every step; and the numpy engine
that re-solves the contexts with an active limit with daqp), and the per-context loop
(pbdqp.reproduce, compiled, one context at a time) scaled from 250 contexts. With limits it also
checks that every posture of every context is inside the limits.
"""

import os
import time

import numpy as np

from _common import machine, table
from pbdqp import Robot, learn, reproduce
from pbdqp.control.batch import reproduce_batch
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points, load
from pbdqp.scenes.maps import grid


def flops_per_context_step(skill, robot, space):
    """Multiply-adds of one unconstrained controller step, counted from the shapes (a lower bound)."""
    n, h3 = robot.n_joints, 3 * robot.n_hands
    D = {k: skill.models[k].n_latent for k in ("theta", "x", "y")}
    nu = D["theta"] if space == "latent" else n
    fk = n * (2 * 9 + 6) + robot.n_hands * n * 9  # rotations, translations, Jacobian columns
    Mx = D["x"] * h3 * n + (D["x"] * n * nu if space == "latent" else 0)
    P = D["x"] * D["x"] * nu + D["x"] * nu * nu
    q = D["theta"] * nu + D["x"] * (D["x"] + D["y"]) + D["x"] * nu
    chol = nu ** 3 / 3 + 2 * nu ** 2
    latents = (n * D["theta"] + h3 * (D["x"] + D["y"]))
    return 2 * (fk + Mx + P + q + chol + latents)


def median_time(fn, repeat=3):
    fn()  # warm-up (compiles the kernel on an installation's first run)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main():
    robot = Robot.hoap2()
    task = load("chess")
    skill = learn(task.demos)
    xs, ys, positions = grid(task.scene, 50)
    objects = np.array([grasp_points(task.scene, p, robot) for p in positions])
    B, T = len(objects), skill.T
    limits = [JointLimits(robot)]
    rows, reference = [], None
    for space in ("latent", "joint"):
        flops = flops_per_context_step(skill, robot, space)
        for label, kw in (("no limits, numba", dict(engine="numba")), ("no limits, numpy", dict(engine="numpy")),
                          ("joint limits, numba (active-set QP)", dict(engine="numba", constraints=limits)),
                          ("joint limits, numpy + daqp re-solves", dict(engine="numpy", solver="daqp", constraints=limits))):
            seconds = median_time(lambda: reproduce_batch(skill, robot, objects, space=space, limits=False, **kw),
                                  repeat=1 if "daqp" in label else 5)
            reference = reference or seconds
            note = ""
            if "constraints" in kw:
                batch = reproduce_batch(skill, robot, objects, space=space, limits=False, **kw)
                inside = np.all(batch.theta >= robot.lower - 1e-9) and np.all(batch.theta <= robot.upper + 1e-9)
                at_limit = (batch.theta <= robot.lower + 1e-9) | (batch.theta >= robot.upper - 1e-9)
                note = (f"every θ inside the limits: {bool(inside)}; contexts at a limit at some step: "
                        f"{int(np.any(at_limit, axis=(1, 2)).sum())}/{B}")
            rows.append((f"reproduce_batch, {space}, {label}", seconds, seconds / (B * (T - 1)) * 1e6, seconds / reference, note))
        subset = objects[:: B // 250][:250]
        loop = median_time(lambda: [reproduce(skill, robot, o, space=space, constraints=limits, limits=False) for o in subset], repeat=1)
        loop = loop / len(subset) * B
        rows.append((f"per-context reproduce loop, {space}, joint limits (250 contexts scaled to {B})", loop,
                     loop / (B * (T - 1)) * 1e6, loop / reference, f"{flops:.0f} flops per unconstrained context-step"))
    print(f"machine: {machine()}")
    print(table(("50 × 50 chess map, 100 steps", "seconds", "µs / context-step", "÷ first row", "note"), rows))
    print(f"\nThe numba kernel runs the contexts on {os.cpu_count()} cores; numpy runs one vectorised step at a time.  "
          "Rerun: python benchmarks/maps.py")


if __name__ == "__main__":
    main()

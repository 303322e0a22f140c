"""Cost-map throughput: a 50 × 50 map of the Chess task (2500 contexts × 100 steps).

Run: python benchmarks/maps.py   (pink from the bench extra: pip install ".[bench]")

Measured in one run: the batched rollout (pbdqp.reproduce_batch) on the whole map, the per-context
loop (pbdqp.reproduce) on a subset scaled to 2500 contexts, and a pink solve_ik loop (100 steps of a
two-hand position task per context) on a subset scaled up likewise.
"""

import os
import time

import numpy as np

from _common import table
from pbdqp import Robot, learn, reproduce
from pbdqp.scenes.maps import grid
from pbdqp.control.batch import reproduce_batch
from pbdqp.scenes import grasp_points, load


def flops_per_context_step(skill, robot, space):
    """Multiply-adds of one controller step, counted from the shapes (a lower bound)."""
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


def pink_rollout_time(robot, n_contexts=5, steps=100):
    import pink
    from pink.tasks import FrameTask, PostureTask

    t0 = time.perf_counter()
    for c in range(n_contexts):
        q = robot.configuration(robot.rest)
        configuration = pink.Configuration(robot.model, robot.model.createData(), q)
        tasks = [FrameTask(h, position_cost=1.0, orientation_cost=0.0) for h in robot.hand_names] + [PostureTask(cost=1e-3)]
        for task, h in zip(tasks, robot.hand_names):
            T = configuration.get_transform_frame_to_world(h).copy()
            T.translation = T.translation + np.array([0.03, 0.01 * c, 0.02])
            task.set_target(T)
        tasks[-1].set_target(q)
        for _ in range(steps):
            v = pink.solve_ik(configuration, tasks, 0.04, solver="proxqp")
            configuration.integrate_inplace(v, 0.04)
    return (time.perf_counter() - t0) / n_contexts


def main():
    robot = Robot.hoap2()
    task = load("chess")
    skill = learn(task.demos)
    xs, ys, positions = grid(task.scene, 50)
    objects = np.array([grasp_points(task.scene, p, robot) for p in positions])
    B, T = len(objects), skill.T
    rows = []
    reference = None
    for space in ("latent", "joint"):
        flops = flops_per_context_step(skill, robot, space)
        batch = {}
        for engine in ("numba", "numpy"):
            reproduce_batch(skill, robot, objects[:50], space=space, engine=engine)  # warm-up (and compile)
            times = []
            for _ in range(3):
                t0 = time.perf_counter()
                reproduce_batch(skill, robot, objects, space=space, engine=engine)
                times.append(time.perf_counter() - t0)
            batch[engine] = float(np.median(times))
        reference = reference or batch["numba"]
        subset = objects[:: B // 50][:50]
        t0 = time.perf_counter()
        for o in subset:
            reproduce(skill, robot, o, space=space)
        loop = (time.perf_counter() - t0) / len(subset) * B
        for engine in ("numba", "numpy"):
            rows.append((f"batched rollout ({space}, {engine})", batch[engine], batch[engine] / (B * (T - 1)) * 1e9,
                         batch[engine] / reference, flops))
        rows.append((f"per-context loop ({space}), 50 contexts scaled to {B}", loop, loop / (B * (T - 1)) * 1e9, loop / reference, flops))
    try:
        pink_one = pink_rollout_time(robot)
        pink_total = pink_one * B
        rows.append((f"pink solve_ik loop, 5 contexts scaled to {B}", pink_total, pink_one / (T - 1) * 1e9, pink_total / reference, float("nan")))
    except ImportError as exc:
        rows.append((f"pink unavailable ({exc})", float("nan"), float("nan"), float("nan"), float("nan")))
    print(table(("50 × 50 chess map, 100 steps", "seconds", "ns / context-step", "time ÷ numba latent", "flops / context-step"), rows))
    print("\nflops: multiply-adds ×2 of the step arithmetic counted from the shapes. The numba kernel runs the")
    print(f"contexts on {os.cpu_count()} cores; numpy runs one vectorised step at a time.  Rerun: python benchmarks/maps.py")


if __name__ == "__main__":
    main()

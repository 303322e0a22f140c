"""The PCA rule on a small and a large robot: variance 0.98 alone (the paper) vs 0.98 with a length
floor on the hand variables x and y (pbdqp's default, 10 mm; and 5 mm), measured by the latent
dimensions kept and the grasp and goal errors of the paper's controller at the scene's inside test
positions.

Run: python benchmarks/pca_rule.py
"""

import numpy as np

from _common import table
from pbdqp import learn, reproduce
from pbdqp.scenes import available, grasp_points, load
from pbdqp.scenes.evaluate import outcome

RULES = (("0.98 (paper)", None), ("0.98 + 10 mm (default)", 0.01), ("0.98 + 5 mm", 0.005))


def inside(task, p):
    centre = np.array(task.scene["object"]["position"], float)
    return bool(np.all(np.abs(np.asarray(p) - centre) <= np.array(task.scene["object"].get("spread", [0, 0, 0])) + 1e-9))


def main():
    rows = []
    for name in available():
        task = load(name)
        if task.demos is None or task.scene.get("mirror_of"):
            continue
        robot = task.robot
        positions = [p for p in task.scene["test"]["positions"] if inside(task, p)]
        for label, length in RULES:
            skill = learn(task.demos, length=length)
            dims = "/".join(str(skill.models[v].pca.n_components) for v in ("theta", "x", "y"))
            grasp, goal = [], []
            for p in positions:
                res = outcome(reproduce(skill, robot, grasp_points(task.scene, p, robot)), task.scene, robot)
                grasp += list(res["grasp_distance"].values())
                goal += list(res["goal_distance"].values())
            rows.append((name, robot.identity()["name"], label, dims, 1000 * np.mean(grasp), 1000 * np.max(grasp),
                         1000 * np.mean(goal), 1000 * np.max(goal)))
    print(table(("task", "robot", "PCA rule", "D θ/x/y", "grasp mean mm", "grasp max mm", "goal mean mm", "goal max mm"), rows))
    print("\nthe paper's controller (analytic, latent space) at the inside test positions; rerun: python benchmarks/pca_rule.py")


if __name__ == "__main__":
    main()

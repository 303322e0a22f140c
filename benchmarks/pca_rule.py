"""The PCA rule on small and large robots: variance 0.98 alone (the paper) vs 0.98 with floors on
what may be dropped (pbdqp's default: 1 cm RMS of the hand variables x and y, 0.02 rad RMS of θ),
measured by the latent dimensions kept, the hand motion that the θ reconstruction loses (FK of the
demonstrated postures rebuilt from the latent θ, worst hand, RMS), and the grasp and goal errors of
the paper's controller (analytic, latent) and of the joint-space QP with joint limits (daqp) at the
scene's inside test positions (a hand the skill never closes has no grasp error: only its goal's counts).

Run: python benchmarks/pca_rule.py
"""

import numpy as np

from _common import table
from pbdqp import learn, reproduce
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points, load
from pbdqp.scenes.evaluate import outcome

TASKS = [("chess", None), ("bucket", None), ("sugar_right", None), ("panda_cube", None), ("baxter_box", None)]
RULES = (("0.98 (paper)", dict(length=None, angle=None)), ("0.98 + 1 cm on x, y", dict(length=0.01, angle=None)),
         ("0.98 + 1 cm, 0.02 rad (default)", dict(length=0.01, angle=0.02)))


def inside(task, p):
    centre = np.array(task.scene["object"]["position"], float)
    return bool(np.all(np.abs(np.asarray(p) - centre) <= np.array(task.scene["object"].get("spread", [0, 0, 0])) + 1e-9))


def main():
    rows = []
    for name, root in TASKS:
        task = load(name, root)
        if task.demos is None or task.scene.get("mirror_of"):
            continue
        robot = task.robot
        positions = [p for p in task.scene["test"]["positions"] if inside(task, p)]
        for label, rule in RULES:
            skill = learn(task.demos, **rule)
            dims = "/".join(str(skill.models[v].pca.n_components) for v in ("theta", "x", "y"))
            errors = []
            for kw in (dict(space="latent", limits=False), dict(solver="daqp", space="joint", constraints=[JointLimits(robot)], limits=False)):
                worst = 0.0
                for p in positions:
                    res = outcome(reproduce(skill, robot, grasp_points(task.scene, p, robot), **kw), task.scene, robot)
                    distances = list(res["grasp_distance"].values()) + list(res["goal_distance"].values())
                    worst = max([worst] + [d for d in distances if d is not None])  # None: a hand the skill never closes
                errors.append(1000 * worst)
            rows.append((name, robot.identity()["name"], label, dims, 1000 * theta_loss(skill, task.demos, robot), *errors))
    print(table(("task", "robot", "PCA rule", "D θ/x/y", "θ drop at hands mm", "paper worst mm", "joint QP worst mm"), rows))
    print("\nworst grasp or goal error at the inside test positions; rerun: python benchmarks/pca_rule.py")


def theta_loss(skill, demos, robot):
    """RMS hand displacement (worst hand, metres) of the demonstrated postures rebuilt from latent θ."""
    pca = skill.models["theta"].pca
    theta = demos.theta.reshape(-1, robot.n_joints)
    e = robot.hands(pca.reconstruct(pca.project(theta))) - robot.hands(theta)
    return float(np.sqrt((e.reshape(len(theta), -1, 3) ** 2).sum(-1).mean(0)).max())


if __name__ == "__main__":
    main()

"""Task frames: the task-parameterized skill beside the paper's model and a shared-mixture TP-GMM,
on the same demonstrations and the same hidden poses.

Run: python benchmarks/task_frames.py

Tasks: chess_turned (the piece turned by |yaw| 0.15–0.3 rad, pushed along its own axis) and
chess_goal (a goal square placed independently of the piece). N hidden poses per task are drawn
inside the demonstrated spreads (positions within 80 % of the spreads). Three models, one
controller code path:

- paper: the paper's y = x − o (the demonstrations' frames ignored);
- per-frame GMMs (pbdqp's task-parameterized skill): one PCA and one GMM per frame, each frame's
  GMR Gaussians mapped through its pose and multiplied;
- shared mixture: the TP-GMM formulation of Calinon's tutorial (2016) and pbdlib — one mixture
  whose components are shared by all frames (fitted, with K by BIC, on the frames' latent views
  side by side), each frame's Gaussians the marginals of those components, then the same
  mapping and product.

A success is a grasp within 1 cm and the object within 1 cm of its goal. Controllers: the paper's
(latent space, analytic step) and the joint-space QP with joint limits (compiled active-set QP).
"""

import time

import numpy as np

from _common import machine, table
from pbdqp import learn, reproduce
from pbdqp.learning.mixture import GMM, select_by_bic
from pbdqp.learning.model import Skill, TrajectoryModel
from pbdqp.qp import JointLimits
from pbdqp.scenes import grasp_points, load
from pbdqp.scenes.folders import draw_contexts
from pbdqp.scenes.evaluate import outcome

N = 30


def shared_mixture(skill):
    """A new skill: ``skill`` with its frames' models replaced by the marginals of one mixture fitted
    on all frames' latent views at once (components shared by the frames)."""
    demos, t = skill.demos, skill.t
    names = skill.frame_models
    models = [skill.models[n] for n in names]
    views = skill.demos.variables()
    xi = [m.pca.project(views[n]) for n, m in zip(names, models)]  # (n, T, D_f) each
    data = np.column_stack([np.tile(t, demos.n)] + [z.reshape(-1, z.shape[2]) for z in xi])
    gmm, scores = select_by_bic(GMM.fit, data, max_components=skill.settings["max_components"],
                                seed=skill.settings["seed"], reg=skill.settings["reg"] * data.var(axis=0))
    shared, start = dict(skill.models), 1
    for name, m, z in zip(names, models, xi):
        idx = np.r_[0, start:start + z.shape[2]]
        start += z.shape[2]
        marginal = GMM(gmm.priors, gmm.means[:, idx], gmm.covariances[:, idx][:, :, idx])
        shared[name] = TrajectoryModel(m.pca, marginal, scores, (m.n, m.T, m.d), m.t_range)
    return Skill(t, shared, skill.h, skill.h_bic_scores, skill.h_constant, demos, skill.settings, robot=skill.robot,
                 frames=skill.frames, object_offsets=skill.object_offsets), gmm.n_components


def main():
    rows, timing = [], []
    for name in ("chess_turned", "chess_goal"):
        task = load(name)
        robot = task.robot
        t0 = time.perf_counter()
        tp = learn(task.demos)
        t_tp = time.perf_counter() - t0
        t0 = time.perf_counter()
        paper = learn(task.demos.replace(frames={}))
        t_paper = time.perf_counter() - t0
        shared, K = shared_mixture(tp)
        timing.append((name, task.demos.n, t_paper, t_tp, K))
        poses = draw_contexts(task.scene, np.random.default_rng(2026), N, yaw=(0.15, 0.3))
        for label, skill in (("paper (y = x − o)", paper), ("per-frame GMMs (pbdqp)", tp), (f"shared mixture (K = {K})", shared)):
            for controller, kw in (("paper's (latent, analytic)", dict(space="latent", limits=False)),
                                   ("joint QP, joint limits", dict(space="joint", constraints=[JointLimits(robot)], limits=False))):
                grasp, goal = [], []
                for p, yaw, frames in poses:
                    rep = reproduce(skill, robot, grasp_points(task.scene, p, robot, yaw=yaw),
                                    frames=frames if skill.frames else None, **kw)
                    rep.frames = frames  # every model is judged against the same goal
                    res = outcome(rep, task.scene, robot)
                    grasp.append(res["grasp_distance"]["r_hand"])
                    goal.append(res["goal_distance"]["r_hand"])
                grasp, goal = np.array(grasp) * 1e3, np.array(goal) * 1e3
                ok = int(((grasp <= 10) & (goal <= 10)).sum())
                rows.append((name, label, controller, f"{ok}/{N}", float(np.median(grasp)), float(np.median(goal)),
                             float(np.percentile(goal, 90))))
    print(f"machine: {machine()}")
    print(table(("task", "model", "controller", "success", "grasp median mm", "goal median mm", "goal p90 mm"), rows))
    print()
    print(table(("task", "demonstrations", "learn, paper (s)", "learn, per-frame GMMs (s)", "shared mixture K"), timing))
    print(f"\n{N} hidden poses per task (seed 2026). Rerun: python benchmarks/task_frames.py")


if __name__ == "__main__":
    main()

"""The two GMR output covariances compared: the paper's β² rule and the moment-matching ("total") rule.

Run: python benchmarks/gmr_rules.py

1. Via-point data (2-D paths that all pass one point at t = 0.5): the covariance trace at the
   via-point divided by its smallest value at the two ends (a constraint shows as a ratio ≪ 1).
2. Calibration on the task demonstrations: the mean H of the demonstrations themselves per variable,
   whose expectation under a well-calibrated Gaussian is D (the latent dimension).
"""

import numpy as np

from _common import table
from pbdqp import TrajectoryModel, learn, targets
from pbdqp.scenes import load


def via_point_ratios():
    rows = []
    for n, noise in ((6, 0.002), (8, 0.01), (8, 0.02), (10, 0.01)):
        for seed in range(3):
            rng = np.random.default_rng(seed)
            t = np.linspace(0, 1, 100)
            X = np.empty((n, 100, 2))
            for i in range(n):
                start, end = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
                w = np.clip(1 - np.abs(t - 0.5) / 0.5, 0, 1)[:, None] ** 2
                X[i] = (1 - w) * (start + (end - start) * t[:, None]) + w * [0.3, -0.2] + noise * rng.normal(size=(100, 2))
            model = TrajectoryModel.fit(t, X)
            out = []
            for rule in ("beta2", "total"):
                size = np.trace(model.reference(covariance=rule).cov, axis1=1, axis2=2)
                out.append(size[50] / size[[5, 95]].min())
            rows.append((n, noise, seed, model.n_components, out[0], out[1]))
    return rows


def calibration():
    rows = []
    for name in ("chess", "bucket", "sugar_right"):
        demos = load(name).demos
        for rule in ("beta2", "total"):
            skill = learn(demos, covariance=rule)
            tg = targets(skill)
            d = skill.demos
            parts = []
            for var in ("theta", "x", "y"):
                V = getattr(d, var)
                r = (V - tg.mean[var]) @ tg.A[var] - tg.xi_hat[var][None]
                parts.append(np.einsum("nti,tij,ntj->nt", r, tg.W[var], r).mean())
            D = [skill.models[v].n_latent for v in ("theta", "x", "y")]
            rows.append((name, rule, *[f"{p:.3g} (D={k})" for p, k in zip(parts, D)]))
    return rows


def main():
    print(table(("n", "noise", "seed", "K", "β² via/ends", "total via/ends"), via_point_ratios()))
    print()
    print(table(("task", "rule", "H of demos, θ", "x", "y"), calibration()))
    print("\nRerun: python benchmarks/gmr_rules.py")


if __name__ == "__main__":
    main()

"""Time of pbdqp.learn and of GMM.fit beside scikit-learn's GaussianMixture on the same data.

Run: python benchmarks/learning.py
"""

import numpy as np
from sklearn.mixture import GaussianMixture

from _common import table, timeit
from pbdqp import GMM, PCA, learn
from pbdqp.scenes import load


def main():
    demos = load("chess").demos  # 7 demonstrations × 100 steps, θ 9, x 6, y 6, h 2
    learn_time = timeit(lambda: learn(demos), repeat=5)[0]
    learn_noalign = timeit(lambda: learn(demos, align=False), repeat=5)[0]
    rows = [("learn (DTW, PCA, GMM + BIC K = 1..10 for θ, x, y, BMM for h)", learn_time * 1e3, "", ""),
            ("learn, align=False", learn_noalign * 1e3, "", "")]
    pca = PCA.fit(demos.theta.reshape(-1, 9))
    X = np.column_stack([np.tile(demos.t, demos.n), pca.project(demos.theta).reshape(-1, pca.n_components)])
    total_ours = total_sk = 0.0
    for K in (1, 3, 5, 7, 10):
        ours = timeit(lambda: GMM.fit(X, K), repeat=5)[0]
        sk = timeit(lambda: GaussianMixture(K, covariance_type="full", reg_covar=1e-6, random_state=0).fit(X), repeat=5)[0]
        L = GMM.fit(X, K).log_likelihood(X)
        L_sk = GaussianMixture(K, covariance_type="full", reg_covar=1e-6, random_state=0).fit(X).score(X) * len(X)
        rows.append((f"GMM.fit K = {K} on [t, ξ^θ] (700 × {X.shape[1]})", ours * 1e3, sk * 1e3, f"L {L:.1f} vs {L_sk:.1f}"))
        total_ours += ours
        total_sk += sk
    rows.append(("GMM.fit, sum over the K above", total_ours * 1e3, total_sk * 1e3, f"ratio {total_ours / total_sk:.2f}"))
    print(table(("what", "pbdqp median ms", "scikit-learn median ms", "note"), rows))
    print("\nRerun: python benchmarks/learning.py")


if __name__ == "__main__":
    main()

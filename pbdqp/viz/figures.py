"""Figures in the spirit of the paper (Figs. 4–6, 8–13); each function returns a matplotlib Figure.

All functions work headless (the Agg backend is selected when no display is set).
"""

from __future__ import annotations

import os

import matplotlib

if not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from ..util.files import save_figure  # noqa: E402

NAMES = {"theta": "θ (joint angles)", "x": "x (hand paths)", "y": "y (hand–object vectors)"}


def _ellipse(mean, cov, **kw):
    w, V = np.linalg.eigh(cov)
    w = np.sqrt(np.maximum(w, 0))
    angle = np.degrees(np.arctan2(V[1, 1], V[0, 1]))
    return Ellipse(mean, 2 * w[1], 2 * w[0], angle=angle, **kw)


def latent_trajectories(skill, name: str = "y", dims=(0, 1)):
    """Fig. 4: demonstrations in the latent space over time, the GMM components as ellipses in the
    (t, ξ_i) planes and the GMR mean ± one standard deviation."""
    model = skill.models[name]
    D = model.n_latent
    fig, axes = plt.subplots(1, max(1, min(len(dims), D)), figsize=(5 * max(1, min(len(dims), D)), 3.5), squeeze=False)
    if D == 0:
        axes[0, 0].set_title(f"{NAMES[name]}: constant, no latent dimension")
        return fig
    demos = getattr(skill.demos, name)
    xi = model.pca.project(demos)
    ref = skill.reference(name)
    for ax, d in zip(axes[0], [d for d in dims if d < D]):
        for k in range(xi.shape[0]):
            ax.plot(skill.t, xi[k, :, d], color="0.6", lw=0.8)
        g = model.gmm
        for k in range(g.n_components):
            idx = [0, d + 1]
            ax.add_patch(_ellipse(g.means[k, idx], g.covariances[k][np.ix_(idx, idx)], facecolor="tab:blue", alpha=0.25, edgecolor="tab:blue"))
        m = ref.latent_mean[:, d]
        s = np.sqrt(ref.latent_cov[:, d, d])
        ax.fill_between(skill.t, m - s, m + s, color="tab:red", alpha=0.3, label="GMR ± σ")
        ax.plot(skill.t, m, color="tab:red", lw=2, label="GMR mean")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"ξ_{d + 1}")
        ax.set_title(f"{NAMES[name]}, K = {g.n_components}")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def _finish(fig, ax, xlabel, ylabel):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def pca_eigenvalues(skill, variance: float | None = None):
    """Fig. 5: cumulative PCA eigenvalues per variable set, with the point of the retained dimension."""
    variance = skill.settings.get("variance", 0.98) if variance is None else variance
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for name, style in zip(("theta", "x", "y"), ("-", "--", "-.")):
        pca = skill.models[name].pca
        k = np.arange(1, len(pca.explained) + 1)
        ax.plot(k, pca.explained, style, marker=".", label=NAMES[name])
        D = pca.n_components
        if D:
            ax.plot([D], [pca.explained[D - 1]], "o", color="k")
    ax.axhline(variance, color="0.5", lw=0.8)
    return _finish(fig, ax, "number of components", "cumulative variance")


def bic_curves(skill):
    """Fig. 6: the BIC score against K for each variable set (and h), the minimum marked."""
    fig, ax = plt.subplots(figsize=(5, 3.5))
    curves = {name: skill.models[name].bic_scores for name in ("theta", "x", "y")}
    curves["h"] = skill.h_bic_scores
    for (name, scores), style in zip(curves.items(), ("-", "--", "-.", ":")):
        if not scores:
            continue
        K = sorted(scores)
        ax.plot(K, [scores[k] for k in K], style, marker=".", label=NAMES.get(name, "h (hands)"))
        best = min(scores, key=scores.get)
        ax.plot([best], [scores[best]], "o", color="k")
    return _finish(fig, ax, "K", "S_BIC")


def _finish_top_view(fig, ax, xlabel, ylabel):
    """Label a top view's axes, keep its metres square, add a small legend."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="best", framealpha=0.6)
    fig.tight_layout()
    return fig


def paper_view(points):
    """(x1, x2) = (−y, x) in mm, the paper's top view, for points (..., 3) in metres."""
    points = np.asarray(points)
    return -points[..., 1] * 1000, points[..., 0] * 1000


#: The top views the figures draw: the paper's (x1, x2) = (−y, x) in mm (HOAP-2's figures), or the
#: world's own (x, y) in metres, for any robot and world frame.
VIEWS = {
    "paper": (paper_view, ("x1 = −y [mm]", "x2 = x [mm]")),
    "world": (lambda p: (np.asarray(p)[..., 0], np.asarray(p)[..., 1]), ("x [m]", "y [m]")),
}


def _view(name):
    if name not in VIEWS:
        raise ValueError(f"view must be one of {sorted(VIEWS)}, got {name!r}")
    return VIEWS[name]


def grid_view(xs, ys, view):
    """(horizontal, vertical, transpose) coordinates of a grid xs × ys (metres) in ``view``."""
    if view == "paper":
        return -np.asarray(ys) * 1000, np.asarray(xs) * 1000, False  # rows of H: x (vertical)
    return np.asarray(xs), np.asarray(ys), True


def hand_paths(skill, robot, reproductions, hands=None, view: str = "paper"):
    """Figs. 8, 10, 12: reproduced vs generalised hand paths seen from above (``view``: "paper", the
    paper's (−y, x) in mm, or "world", the world's (x, y) in metres), with the object and start
    positions (legend of Fig. 7)."""
    project, (xlabel, ylabel) = _view(view)
    reproductions = list(reproductions if isinstance(reproductions, (list, tuple)) else [reproductions])
    hands = range(robot.n_hands) if hands is None else hands
    fig, ax = plt.subplots(figsize=(5, 5))
    xhat = skill.reference("x").mean
    theta_hat = robot.hands(skill.reference("theta").mean)
    for k in hands:
        sl = slice(3 * k, 3 * k + 3)
        for i, rep in enumerate(reproductions):
            first = k == 0 and i == 0
            ax.plot(*project(rep.x[:, sl]), "-", color="k", lw=1.5, label="reproduced" if first else None)
            ax.plot(*project(rep.object_position[sl]), "o", color="tab:orange", ms=8, label="object o" if first else None)
            ax.plot(*project(rep.x[0, sl]), "x", color="k", ms=8, label="start" if first else None)
        ax.plot(*project(xhat[:, sl]), "--", color="tab:blue", label="generalised x̂" if k == 0 else None)
        ax.plot(*project(theta_hat[:, sl]), ":", color="tab:green", label="from θ̂" if k == 0 else None)
    return _finish_top_view(fig, ax, xlabel, ylabel)


def hand_orientations(skill, robot, reproductions=()):
    """The orientation coordinates of the hands held in orientation over time, like the positions:
    per hand the three components of its rotation vector φ = Log(R_refᵀR) (degrees, relative to
    the hand's orientation at the robot's rest posture), the demonstrations (grey), the generalised
    x̂ ± 2σ (blue) and the reproductions (black)."""
    if not robot.orientation:
        raise ValueError("the robot holds no hand in orientation (Robot.from_urdf(..., orientation=[...]))")
    reproductions = list(reproductions if isinstance(reproductions, (list, tuple)) else [reproductions])
    m = len(robot.orientation)
    fig, axes = plt.subplots(m, 3, figsize=(12, 3 * m), squeeze=False)
    ref = skill.reference("x")
    scale = np.degrees(1.0) / robot.orientation_length  # x_φ (metres) → φ (degrees)
    demos = skill.demos.x if skill.demos is not None else np.zeros((0, skill.T, robot.n_x))
    for i, hand in enumerate(robot.orientation):
        for c in range(3):
            row = 3 * robot.n_hands + 3 * i + c
            ax = axes[i, c]
            for d in demos:
                ax.plot(skill.t, d[:, row] * scale, color="0.65", lw=0.8)
            mean, sd = ref.mean[:, row] * scale, np.sqrt(ref.cov[:, row, row]) * scale
            ax.fill_between(skill.t, mean - 2 * sd, mean + 2 * sd, color="tab:blue", alpha=0.25, label="x̂ ± 2σ")
            ax.plot(skill.t, mean, color="tab:blue", lw=2, label="generalised x̂")
            for k, rep in enumerate(reproductions):
                ax.plot(rep.t, rep.x[:, row] * scale, color="k", lw=1.2, label="reproduced" if k == 0 else None)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"φ_{'xyz'[c]} [deg]")
            if c == 1:
                ax.set_title(f"{hand}: rotation from its rest orientation")
    axes[0, 0].legend(fontsize=7, loc="best", framealpha=0.6)
    fig.tight_layout()
    return fig


def plot_cost_map(xs, ys, H, title="mean H", positions=None, view: str = "paper"):
    """Figs. 9, 11, 13: the mean H over object positions (grid xs × ys, metres), seen from above
    (``view`` as in :func:`hand_paths`)."""
    project, (xlabel, ylabel) = _view(view)
    fig, ax = plt.subplots(figsize=(5, 4.5))
    X1, X2, transpose = grid_view(xs, ys, view)
    values = np.log10(np.asarray(H))
    mesh = ax.pcolormesh(X1, X2, values.T if transpose else values, shading="auto", cmap="viridis_r")
    fig.colorbar(mesh, ax=ax, label="log10 mean H")
    if positions is not None:
        ax.plot(*project(np.asarray(positions)), "w+", ms=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.set_aspect("equal")
    fig.tight_layout()
    return fig


def plot_selection_map(xs, ys, left_better, view: str = "paper"):
    """Fig. 13 (bottom right): where the left-arm skill gives the lower H (black); ``view`` as in
    :func:`hand_paths` (the red line is the plane y = 0)."""
    _, (xlabel, ylabel) = _view(view)
    fig, ax = plt.subplots(figsize=(5, 4.5))
    X1, X2, transpose = grid_view(xs, ys, view)
    values = np.asarray(left_better, float)
    ax.pcolormesh(X1, X2, values.T if transpose else values, shading="auto", cmap="gray_r", vmin=0, vmax=1)
    (ax.axhline if transpose else ax.axvline)(0.0, color="tab:red", lw=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title("black: H_left < H_right")
    ax.set_aspect("equal")
    fig.tight_layout()
    return fig


def held_out_paths(evaluation, view: str = "world"):
    """The held-out demonstrations' hand paths (grey) beside their reproductions by skills learned
    without them (black), seen from above, each reproduction's end marked: a cross-validation's
    figure (:func:`pbdqp.evaluation.evaluate`)."""
    project, (xlabel, ylabel) = _view(view)
    fig, ax = plt.subplots(figsize=(5, 5))
    for i, (held, rep) in enumerate(zip(evaluation.held_out_paths, evaluation.reproduced_paths)):
        for k in range(np.asarray(held).shape[1] // 3):
            sl = slice(3 * k, 3 * k + 3)
            first = i == 0 and k == 0
            ax.plot(*project(np.asarray(held)[:, sl]), "-", color="0.6", lw=2.5, label="held-out demonstration" if first else None)
            ax.plot(*project(np.asarray(rep)[:, sl]), "-", color="k", lw=1.0, label="reproduced without it" if first else None)
            ax.plot(*project(np.asarray(rep)[-1, sl]), "x", color="tab:red", ms=6, label="reproduced end" if first else None)
    return _finish_top_view(fig, ax, xlabel, ylabel)


def latency_profile(results, solvers, path):
    """Every backend's per-problem latency, sorted (a runtime profile in the manner of qpbenchmark's
    plots): cold solid, warm dashed, milliseconds on a log axis; ``results`` the rows of a
    :class:`pbdqp.benchmarking.Comparison`. Returns the PNG's path."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, name in enumerate(solvers):
        colour = f"C{k % 10}"
        for start, style in (("cold", "-"), ("warm", "--")):
            t = np.sort([1e3 * r["runtime"] for r in results if r["solver"] == name and r["start"] == start and r["found"]])
            if t.size:
                ax.plot(np.arange(1, t.size + 1) / t.size, t, style, color=colour, label=f"{name} ({start})" if start == "cold" or k == 0 else None)
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("fraction of the problems solved within")
    ax.set_ylabel("latency [ms]")
    ax.set_title("per-problem latency (solid: cold, dashed: warm; grey: 1 ms)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path

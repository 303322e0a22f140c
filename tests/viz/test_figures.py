"""Meshcat playback opened in a real headless Chromium, and the paper's figures (headless)."""

import shutil

import numpy as np

from pbdqp.viz import figures as plots
from learned import learned

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def test_figures_draw_the_expected_artists(chess, hoap2, tmp_path):
    from matplotlib.patches import Ellipse

    task, skill, rep = chess
    fig = plots.latent_trajectories(skill, "y", dims=(0, 1))
    K = skill.y.n_components
    for ax in fig.axes[:2]:
        assert sum(isinstance(p, Ellipse) for p in ax.patches) == K
        assert len(ax.lines) == skill.demos.n + 1  # the demonstrations and the GMR mean
    fig.savefig(tmp_path / "fig4.png")
    fig = plots.pca_eigenvalues(skill)
    assert len([l for l in fig.axes[0].lines if l.get_label() in plots.NAMES.values()]) == 3  # one curve per variable
    fig = plots.bic_curves(skill)
    assert len([l for l in fig.axes[0].lines if not l.get_label().startswith("_")]) == 4  # θ, x, y, h
    fig = plots.hand_paths(skill, hoap2, [rep])
    assert len(fig.axes[0].lines) >= 2 * 5
    xs, ys = np.linspace(0.05, 0.2, 5), np.linspace(-0.1, 0.0, 4)
    fig = plots.plot_cost_map(xs, ys, np.ones((5, 4)) + np.arange(20).reshape(5, 4))
    assert fig.axes[0].collections
    fig = plots.plot_selection_map(xs, ys, np.arange(20).reshape(5, 4) % 2 == 0)
    fig.savefig(tmp_path / "sel.png")
    for name in ("fig4.png", "sel.png"):
        assert (tmp_path / name).stat().st_size > 5000


def test_orientation_figure_draws_the_rotation_coordinates(tmp_path):
    """Three panels per hand held in orientation; each holds the demonstrations, x̂ and the
    reproduction, whose curve is the reproduction's rotation vector from the rest orientation in
    degrees (scipy on pinocchio's rotations)."""
    import pytest
    pytest.importorskip("cmeel", reason="example-robot-data is not installed")
    from scipy.spatial.transform import Rotation

    from pbdqp import reproduce
    from pbdqp.scenes import load

    task, skill = learned("panda_down")
    robot = task.robot
    rep = reproduce(skill, robot, [0.5, 0.0, 0.1])
    fig = plots.hand_orientations(skill, robot, [rep])
    assert len(fig.axes) == 3
    R_rest = robot.hand_poses(robot.rest)[1][0]
    phi = np.degrees(Rotation.from_matrix(R_rest.T @ robot.hand_poses(rep.theta)[1][:, 0]).as_rotvec())
    for c, ax in enumerate(fig.axes):
        assert len(ax.lines) == skill.demos.n + 2
        np.testing.assert_allclose(ax.lines[-1].get_ydata(), phi[:, c], atol=1e-6)
    fig.savefig(tmp_path / "turn.png")
    assert (tmp_path / "turn.png").stat().st_size > 5000
    with pytest.raises(ValueError, match="holds no hand in orientation"):
        plots.hand_orientations(skill, load("chess").robot)

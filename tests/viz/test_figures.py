"""Meshcat playback opened in a real headless Chromium, and the paper's figures (headless)."""

import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pbdqp import learn, reproduce
from pbdqp.viz import figures as plots
from pbdqp.scenes import grasp_points, load

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def chess(hoap2):
    task = load("chess")
    skill = learn(task.demos)
    rep = reproduce(skill, hoap2, grasp_points(task.scene, task.scene["object"]["position"], hoap2), space="joint")
    return task, skill, rep


@pytest.fixture(scope="module")
def page(chess, hoap2, tmp_path_factory):
    from pbdqp.viz import Playback

    task, skill, rep = chess
    path = tmp_path_factory.mktemp("viz") / "playback.html"
    with Playback(hoap2) as pb:
        assert pb.url.startswith("http://127.0.0.1:")
        pb.add_scene(task.scene)
        pb.add(rep, demos=skill.demos, skill=skill, ellipsoid_steps=(40,))
        pb.save_html(path)
        proc = pb.vis.window.server_proc
    assert proc.poll() is not None  # the server is gone once the playback is closed
    return path


def page_commands(html):
    """The meshcat commands embedded in a static page (base64 msgpack blobs)."""
    import base64
    import re

    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'base64,([A-Za-z0-9+/=]+)"', html)]


def screenshot(url, path, virtual_ms, profile):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
           "--disable-quic", f"--user-data-dir={profile}", "--window-size=640,480",
           f"--virtual-time-budget={virtual_ms}", f"--screenshot={path}", url]
    subprocess.run(cmd, capture_output=True, timeout=120)
    import matplotlib.image as mpimg

    return mpimg.imread(str(path))[:, :, :3]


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

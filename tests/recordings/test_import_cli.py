"""`pbdqp import` then `pbdqp run NAME --tasks DIR`: learned from recordings, reproduced, played back."""

import json
import tomllib

import numpy as np

from pages import page_commands
from commands import run_cli
from pbdqp.scenes import load


def run(*args, cwd):
    return run_cli(*args, cwd=cwd)  # in this process (tests/commands.py)


def test_import_then_run_reproduces_at_the_demonstrated_targets(reaching_set, panda, tmp_path):
    files = [str(f) for f in reaching_set["files"]]
    base = ["--robot", str(panda.urdf_path), "--hands", "panda_hand_tcp", "--joints", ",".join(panda.joint_names),
            "--tasks", "tasks"]
    proc = run("import", "reach", *files, *base, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for word in ("file", "duration [s]", "trimmed start [s]", "end point [m]", "flag", reaching_set["far"],
                 "mm from the median end of the others", "flagged (kept; leave out with --drop)"):
        assert word in proc.stdout, word
    again = run("import", "reach", *files, *base, cwd=tmp_path)
    assert again.returncode == 2 and "holds a task already" in again.stderr  # never overwritten silently
    proc = run("import", "reach", *files, *base, "--drop", reaching_set["far"], reaching_set["cut"], "--force", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    task = load("reach", tmp_path / "tasks")
    assert task.demos.n == 8 and task.scene["goal"]["of"] == "hand"
    assert reaching_set["far"] not in task.scene["recordings"]
    with open(tmp_path / "tasks" / "reach" / "scene.toml", "rb") as fh:
        assert tomllib.load(fh)["robot"]["joints"] == panda.joint_names
    mode = lambda name: (tmp_path / "tasks" / "reach" / name).stat().st_mode & 0o777  # noqa: E731
    assert mode("scene.toml") == mode("demos.npz") == 0o666 & ~current_umask()  # as open() would, not mkstemp's 0o600
    proc = run("run", "reach", "--tasks", "tasks", "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "out" / "reach" / "results.json").read_text())
    targets = np.array(task.scene["test"]["positions"])
    reached = [np.linalg.norm(np.array(r["object_final"]["panda_hand_tcp"]) - targets[k])
               for k, r in enumerate(r for r in data["results"][-len(targets):])]
    # the hand ends near every demonstrated target (their spread is ~20 cm)
    assert len(reached) == 8 and max(reached) < 0.02, reached
    html = (tmp_path / "out" / "reach" / "playback.html").read_text()
    drawn = {c["path"] for c in page_commands(html) if c["type"] == "set_object"}
    for i in range(8):  # the playback shows the imported demonstrations
        assert f"/meshcat/reproduction/demos/0/{i}" in drawn


def current_umask() -> int:
    import os
    mask = os.umask(0)
    os.umask(mask)
    return mask

"""Cross-validation on a task's own demonstrations (pbdqp.evaluate, `pbdqp evaluate`): each fold
learns on the other demonstrations and reproduces the held-out one's context; checked against a
leave-one-out written out here, and the command's table, evaluation.json and figure."""

import json
import warnings

import numpy as np
import pytest

from commands import run_cli
from pbdqp import evaluate, reproduce
from pbdqp.evaluation import closest_point_distance, fold_indices
from pbdqp.learning.demos import DemoSet
from pbdqp.recordings import import_recordings
from pbdqp.recordings.synthetic import write_reaching_set
from pbdqp.scenes import load

from learned import learn_once


@pytest.fixture(scope="module")
def reaches(tmp_path_factory):
    """Five written reaching recordings of the Panda, imported into a task folder (with four, each fold
    learns from three and the held-out ends are centimetres off: too few to generalise)."""
    robot = load("panda_cube").robot
    root = tmp_path_factory.mktemp("evaluate")
    write_reaching_set(root / "recordings", robot, n=5, seed=11, fmt="csv", far_end=False, cut_short=False,
                       extra_topics=False)
    result = import_recordings("reach", sorted((root / "recordings").glob("*.csv")), robot, tasks=root / "tasks")
    return robot, result.demos, root


def test_leave_one_out_equals_one_written_out_by_hand(reaches):
    robot, demos, _ = reaches
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # held-out starts lie outside the others: said, expected
        result = evaluate(demos, robot, progress=False)
        by_hand = []
        for k in range(demos.n):
            keep = [i for i in range(demos.n) if i != k]
            skill = learn_once(DemoSet(demos.t, demos.theta[keep], demos.x[keep], demos.h[keep], demos.objects[keep]))
            rep = reproduce(skill, robot, demos.objects[k], theta0=demos.theta[k, 0])
            by_hand.append((np.linalg.norm(rep.x[-1, :3] - demos.x[k, -1, :3]),
                            np.mean([np.linalg.norm(demos.x[k, :, :3] - p, axis=1).min() for p in rep.x[:, :3]])))
    assert [f.demonstration for f in result.folds] == demos.meta["files"]
    np.testing.assert_allclose([f.end_error for f in result.folds], [e for e, _ in by_hand], atol=1e-9)
    np.testing.assert_allclose([f.path_distance for f in result.folds], [d for _, d in by_hand], atol=1e-9)
    assert all(f.grasp_error is None for f in result.folds)  # a reach: no hand closes
    assert all(0 < f.fastest <= 1 + 1e-9 for f in result.folds)  # within the URDF's speeds
    summary = result.summary()
    assert summary["end_error"]["median"] <= 0.005 and summary["folds"] == demos.n


def test_folds_and_distances_worked_by_hand():
    assert [list(f) for f in fold_indices(5, 2)] == [[0, 1, 2], [3, 4]]
    assert [list(f) for f in fold_indices(3, "loo")] == [[0], [1], [2]]
    for bad in (1, 6, "3", True):
        with pytest.raises(ValueError, match="folds must be 'loo' or an integer from 2"):
            fold_indices(5, bad)
    a = np.array([[0.0, 0, 0], [1, 0, 0]])
    b = np.array([[0.0, 1, 0], [1, 2, 0], [5, 5, 5]])
    assert closest_point_distance(a, b) == pytest.approx((1 + np.sqrt(2)) / 2)  # (1,0,0) is √2 from (0,1,0)


def test_too_few_demonstrations_are_refused(reaches):
    robot, demos, _ = reaches
    two = DemoSet(demos.t, demos.theta[:2], demos.x[:2], demos.h[:2], demos.objects[:2])
    with pytest.raises(ValueError, match="at least 3 demonstrations"):
        evaluate(two, robot, progress=False)


def test_the_command_writes_its_table_json_and_figure(reaches):
    _, demos, root = reaches
    proc = run_cli("evaluate", "reach", "--tasks", str(root / "tasks"), "--folds", "2", "--out", str(root / "out"))
    assert proc.returncode == 0, proc.stderr
    for word in ("held out", "end err [mm]", "path dist [mm]", "fastest / URDF", "2 folds"):
        assert word in proc.stdout, word
    header = next(line for line in proc.stdout.splitlines() if line.strip().startswith("held out"))
    for column in ("held out", "fold", "end err [mm]", "grasp err [mm]", "path dist [mm]", "fastest / URDF", "reached", "outside"):
        assert column in header and f"\n- {column}: " in proc.stdout, column  # every column printed is explained
    data = json.loads((root / "out" / "reach" / "evaluation.json").read_text())
    assert [f["demonstration"] for f in data["folds"]] == demos.meta["files"]
    assert all({"end_error", "path_distance", "fold"} <= set(f) for f in data["folds"])
    assert [f["fold"] for f in data["folds"]] == [0, 0, 0, 1, 1]
    assert data["summary"]["folds"] == 5 and (root / "out" / "reach" / "held_out_paths.png").stat().st_size > 0
    bad = run_cli("evaluate", "reach", "--tasks", str(root / "tasks"), "--folds", "one", "--out", str(root / "out"))
    assert bad.returncode == 2 and "--folds must be 'loo' or an integer" in bad.stderr

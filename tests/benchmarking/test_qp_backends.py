"""The QP backends compared on the controller's own step problems (pbdqp.benchmarking, `pbdqp
solvers`): the problems are the controller's, the reference is its step, the summary's arithmetic
is worked by hand, results.csv has qpbenchmark's columns."""

import csv

import numpy as np
import pytest

from commands import run_cli
from learned import learned
from pbdqp.benchmarking import compare_solvers, shifted_geometric_mean, step_problems
from pbdqp.benchmarking.qp_backends import CSV_COLUMNS


@pytest.fixture(scope="module")
def chess_steps():
    task, skill = learned("chess")
    robot = task.robot
    start = robot.clip(skill.demos.theta[0, 0] + 0.3 * (-1.0) ** np.arange(robot.n_joints))
    return step_problems(skill, robot, task.demos.objects[0], theta0=start)


def test_shifted_geometric_mean_worked_by_hand():
    assert shifted_geometric_mean([1.0, 3.0], 1.0) == pytest.approx(np.sqrt(2 * 4) - 1)
    assert shifted_geometric_mean([2.0, np.nan, None], 0.0) == pytest.approx(2.0)  # what a backend does not give is left out
    assert np.isnan(shifted_geometric_mean([], 1.0))


def test_two_backends_on_the_controllers_steps(chess_steps, tmp_path):
    n = len(chess_steps)  # 99 steps and the few the phase waited for the arm to join the skill
    assert n >= 99 and sum(p.G is not None for _, p, _ in chess_steps) == n  # the limits are rows
    result = compare_solvers({"chess": chess_steps}, ["daqp", "active_set"], progress=False)
    assert len(result.results) == 2 * 2 * n
    summary = {r["solver"]: r for r in result.summary()}
    assert summary["daqp"]["solved"] == 1.0 and summary["daqp"]["error"] <= 1e-12  # the reference is daqp's own step
    assert summary["active_set"]["solved"] == 1.0 and summary["active_set"]["error"] <= 1e-8
    cold = [r["runtime"] for r in result.results if r["solver"] == "daqp" and r["start"] == "cold"]
    assert summary["daqp"]["cold"]["p50"] == pytest.approx(float(np.median(cold)))
    result.write_csv(tmp_path / "results.csv")
    with open(tmp_path / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS[:8] + ("start", "error") and len(rows) == 396
    assert CSV_COLUMNS[:8] == ("problem", "solver", "settings", "runtime", "found", "primal_residual", "dual_residual",
                               "duality_gap")  # qpbenchmark's own schema first
    with pytest.raises(ValueError, match="unknown or uninstalled solver"):
        compare_solvers({"chess": chess_steps}, ["nosuch"], progress=False)


def test_the_command_prints_the_table_and_writes_results_csv(tmp_path):
    proc = run_cli("solvers", "chess", "--solvers", "daqp,active_set", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    for word in ("99 step problems", "runtime sgm [ms]", "warm p50 [ms]", "legend: sgm", "active_set", "daqp"):
        assert word in proc.stdout, word
    assert (tmp_path / "solvers" / "results.csv").is_file()
    bad = run_cli("solvers", "chess", "--solvers", "nosuch", "--out", str(tmp_path))
    assert bad.returncode == 2 and "unknown or uninstalled solver(s) nosuch" in bad.stderr


def test_the_default_backend_solves_every_step_daqp_solves():
    """About 200 step problems of the default controller (chess and the Panda cube, random inside
    positions, starts 0.3 rad away with random signs: the limits bind in some): the compiled active
    set (solver "auto" with limits) solves every one daqp solves, to the same step (1e-8)."""
    from pbdqp.qp.solvers import Solver, SolverError
    from pbdqp.scenes import grasp_points

    rng = np.random.default_rng(38)
    problems = []
    for name in ("chess", "panda_cube"):
        task, skill = learned(name)
        robot = task.robot
        centre, spread = np.array(task.scene["object"]["position"]), np.array(task.scene["object"]["spread"])
        p = centre + rng.uniform(-1, 1, 3) * spread
        start = robot.clip(skill.demos.theta[0, 0] + 0.3 * rng.choice([-1.0, 1.0], robot.n_joints))
        problems += step_problems(skill, robot, grasp_points(task.scene, p, robot), theta0=start)
    assert len(problems) >= 198
    bound = 0
    for _, problem, _ in problems:
        try:
            reference = Solver("daqp").solve(problem)
        except SolverError:
            continue
        step = Solver("active_set").solve(problem)
        np.testing.assert_allclose(step.u, reference.u, atol=1e-8)
        bound += bool(reference.active)
    assert bound > 0  # some steps had a limit row active

"""The QP backends compared on the controller's own step problems (pbdqp.benchmarking, `pbdqp
solvers`): the problems are the controller's, the reference is its step, the summary's arithmetic
is worked by hand, results.csv has qpbenchmark's columns."""

import csv
import shutil

import numpy as np
import pytest

from commands import run_cli
from learned import learned
from pbdqp.benchmarking import compare_solvers, crossing_half_space, shifted_geometric_mean, step_problems
from pbdqp.benchmarking.qp_backends import CSV_COLUMNS


@pytest.fixture(scope="module")
def chess_steps():
    task, skill = learned("chess")
    robot = task.robot
    start = robot.clip(skill.demos.theta[0, 0] + 0.3 * (-1.0) ** np.arange(robot.n_joints))
    return step_problems(skill, robot, task.demos.objects[0], theta0=start)


def test_the_half_space_problems_meet_their_plane():
    """crossing_half_space puts a plane across the hand's path: the start is inside, the controller's
    steps with it keep the hand on its side (within the linearisation's 2 mm) and reach the plane
    (within 2 mm) at some steps, and those steps' problems carry the plane's row."""
    task, skill = learned("chess")
    robot = task.robot
    start = robot.clip(skill.demos.theta[0, 0] + 0.3 * (-1.0) ** np.arange(robot.n_joints))
    plane = crossing_half_space(skill, robot, task.demos.objects[0], theta0=start)
    k = plane.hand_index(robot)
    side = lambda theta: float(plane.normal @ robot.hands(theta)[3 * k:3 * k + 3] - plane.offset)  # noqa: E731
    assert side(start) > 0.01
    steps = step_problems(skill, robot, task.demos.objects[0], theta0=start, constraints=[plane])
    gaps = np.array([side(state.theta + state.S @ u) for state, _, u in steps])
    assert gaps.min() >= -2e-3 and np.sum(gaps < 2e-3) >= 3
    plain = step_problems(skill, robot, task.demos.objects[0], theta0=start)
    assert steps[0][1].G.shape[0] == plain[0][1].G.shape[0] + 1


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
    assert tuple(rows[0]) == CSV_COLUMNS[:8] + ("start", "error", "analytic_error", "status", "set") and len(rows) == 4 * n
    assert CSV_COLUMNS[:8] == ("problem", "solver", "settings", "runtime", "found", "primal_residual", "dual_residual",
                               "duality_gap")  # qpbenchmark's own schema first
    with pytest.raises(ValueError, match="unknown or uninstalled solver"):
        compare_solvers({"chess": chess_steps}, ["nosuch"], progress=False)


def _report_table(report: str, title: str) -> dict:
    """solver → {column: cell} of the Markdown table under ``## title`` in report.md."""
    block = report.split(f"## {title}\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
    split = lambda line: [c.strip() for c in line.strip().strip("|").split("|")]  # noqa: E731
    headers = split(block[0])
    return {cells[0]: dict(zip(headers, cells)) for cells in map(split, block[2:])}


def test_the_command_prints_the_table_and_writes_results_csv(tmp_path):
    """End to end: the tables, every column in the legend, report.md's numbers recomputed from
    results.csv (solved shares, cold medians, failures by status), problems named by their files;
    a second run from a folder of problems keeps their names and leaves only its own problems."""
    proc = run_cli("solvers", "chess", "--solvers", "daqp,active_set", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    for word in ("198 step problems", "joint space", "'TASK+half-space'", "time limit 2 s per problem",
                 "whole-horizon QP of optimize_trajectory on chess",
                 "settings: default, whole-horizon QPs", "runtime sgm [ms]", "warm p50 [ms]", "warm/cold p50", "over 1 ms", "vs analytic [rad]",
                 "settings: default", "active_set", "daqp", "which to pick", "not solved, by status"):
        assert word in proc.stdout, word
    from pbdqp.benchmarking.qp_backends import HEADERS
    for header in HEADERS:
        if header != "valid" or "valid  " in proc.stdout:  # valid: only where qpbenchmark gives its tolerances
            assert f"- {header}: " in proc.stdout, header
    out = tmp_path / "solvers"
    assert (out / "results.csv").is_file() and (out / "latency.png").stat().st_size > 10_000
    assert len(list((out / "problems").glob("*.npz"))) == 199 and "class PbdqpSteps(TestSet)" in (out / "pbdqp_steps.py").read_text()
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["set"] for r in rows} == {"chess", "chess+half-space", "chess+horizon"}
    assert {r["problem"] + ".npz" for r in rows} == {p.name for p in (out / "problems").glob("*.npz")}  # named by their files
    report = (out / "report.md").read_text()
    assert "versions: pbdqp" in report and "qpsolvers" in report and "active_set" in report
    assert "python pbdqp_steps.py run" in report and "latency.png" in report
    table = _report_table(report, "settings: default")
    for solver in ("daqp", "active_set"):  # every number of the report's row from the CSV, by hand
        mine = [r for r in rows if r["solver"] == solver and not r["set"].endswith("+horizon")]
        cold = [r for r in mine if r["start"] == "cold"]
        solved = sum(r["found"] == "True" and float(r["error"]) <= 1e-6 for r in cold)
        share = "100 %" if solved == len(cold) else f"{min(round(100 * solved / len(cold), 1), 99.9):.1f} %"
        assert table[solver]["solved"] == share
        assert float(table[solver]["cold p50 [ms]"]) == pytest.approx(
            1e3 * np.median([float(r["runtime"]) for r in cold if r["found"] == "True"]), abs=6e-4)
        assert float(table[solver]["largest error [rad]"]) == pytest.approx(
            max(float(r["error"]) for r in cold if r["found"] == "True"), rel=0.06, abs=1e-30)
        failed = sum(not (r["found"] == "True" and float(r["error"]) <= 1e-6) for r in rows if r["solver"] == solver)
        line = next(x for x in report.split("## Not solved, by status")[1].splitlines() if x.startswith(f"- {solver}: "))
        assert line.startswith(f"- {solver}: none of") if failed == 0 else line.startswith(f"- {solver}: {failed} of"), line
    assert "## Which to pick" in report and "- steps (" in report and "- whole-horizon QPs (1 problem)" in report
    steps_only = tmp_path / "steps"  # the folder read back without its whole-horizon QP (daqp takes a second for it, twice)
    steps_only.mkdir()
    for path in (out / "problems").glob("*.npz"):
        if "horizon" not in path.name:
            shutil.copy(path, steps_only / path.name)
    again = run_cli("solvers", "--problems", str(steps_only), "--solvers", "daqp", "--out", str(tmp_path))
    assert again.returncode == 0, again.stderr
    assert "198 problems of" in again.stdout and "reference: daqp's solution" in again.stdout
    assert sorted(p.name for p in (out / "problems").glob("*.npz")) == sorted(p.name for p in steps_only.glob("*.npz"))
    with open(out / "results.csv") as fh:
        assert {r["problem"] + ".npz" for r in csv.DictReader(fh)} == {p.name for p in steps_only.glob("*.npz")}
    import qpsolvers

    from pbdqp.benchmarking import uninstalled_backends
    missing = uninstalled_backends()  # what the default run's head line names as not compared
    assert "daqp" not in missing and set(missing).isdisjoint(qpsolvers.available_solvers)
    for given, said in (("nosuch", "unknown or uninstalled solver(s) nosuch"), (",", "--solvers ',' names no solver"),
                        ("daqp,analytic", "analytic (the closed form −P⁻¹q) takes no constraint")):
        bad = run_cli("solvers", "chess", "--solvers", given, "--out", str(tmp_path / "bad"))
        assert bad.returncode == 2 and said in bad.stderr, bad.stderr
        assert not (tmp_path / "bad").exists()


def test_shares_never_round_a_failure_away_and_a_folders_analytic_run_is_refused(chess_steps):
    from pbdqp.benchmarking.qp_backends import percent

    assert [percent(x) for x in (1.0, 3334 / 3348, 0.9996, 1e-4, 0.0, 0.5)] == ["100 %", "99.6 %", "99.9 %", "0.1 %", "0 %",
                                                                                  "50.0 %"]
    with pytest.raises(ValueError, match="analytic .* takes no constraint, and 3 of the 3 problems"):
        compare_solvers({"chess": chess_steps[:3]}, ["analytic"], progress=False)
    assert shifted_geometric_mean([1e-24, 0.0], 1e-9) >= 0.0  # of values ≥ 0 never below 0 by round-off


def test_the_picks_rank_who_solved_every_problem_by_runtime(chess_steps):
    """Hand-made results: the fastest that solved all first, the one that missed one last."""
    from pbdqp.benchmarking.qp_backends import Comparison
    from pbdqp.benchmarking.report import failures_text, picks_text

    def row(solver, k, runtime, found=True, error=0.0, status="solved"):
        return {"problem": f"a__{k}", "solver": solver, "settings": "default", "start": "cold", "set": "a",
                "runtime": runtime, "found": found, "error": error, "status": status}

    results = [row("fast", k, 1e-4) for k in range(4)] + [row("slow", k, 4e-4) for k in range(4)] + \
        [row("fastest", k, 1e-5, found=k > 0, status="solved" if k else "found no solution") for k in range(4)]
    comparison = Comparison(results=results, solvers=["fastest", "slow", "fast"], families={"a": "steps"})
    (pick,) = comparison.picks()
    assert [r[0] for r in pick["ranked"]] == ["fast", "slow", "fastest"] and pick["problems"] == 4
    assert "fast, the fastest that solved every one (runtime sgm 0.1 ms); runner-up slow (0.4 ms, 4× as long)" in picks_text(comparison)
    assert "- fastest: 1 of 4 — found no solution ×1" in failures_text(comparison) and "- fast: none of 4" in failures_text(comparison)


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


def test_a_wrong_or_raising_backend_fails_its_problems_and_the_comparison_goes_on(chess_steps, monkeypatch):
    """Teeth: a backend that returns daqp's step perturbed by 1e-4 rad is found but not solved (its
    error counted); one that raises is reported in the status column; daqp beside them is untouched."""
    from pbdqp.qp.solvers import REGISTRY
    from pbdqp.qp.solvers.qpsolvers_ import QpsolversBackend

    class Perturbed(QpsolversBackend):
        def solve(self, problem, settings):
            sol = super().solve(problem, settings)
            sol.u = sol.u + 1e-4
            return sol

    class Raising(QpsolversBackend):
        def solve(self, problem, settings):
            raise RuntimeError("segfault averted")

    monkeypatch.setitem(REGISTRY, "perturbed", lambda: Perturbed("daqp"))
    monkeypatch.setitem(REGISTRY, "raising", lambda: Raising("daqp"))
    steps = {"chess": chess_steps[:20]}
    result = compare_solvers(steps, ["perturbed", "raising", "daqp"], progress=False)
    summary = {r["solver"]: r for r in result.summary()}
    assert summary["perturbed"]["solved"] == 0.0 and summary["perturbed"]["error"] == pytest.approx(1e-4, rel=1e-6)
    assert all(r["found"] for r in result.results if r["solver"] == "perturbed")
    raised = [r for r in result.results if r["solver"] == "raising"]
    assert len(raised) == 40 and not any(r["found"] for r in raised)
    assert all(r["status"] == "RuntimeError: segfault averted" for r in raised)
    assert summary["raising"]["solved"] == 0.0 and summary["daqp"]["solved"] == 1.0


def test_a_stalling_or_crashing_backend_is_stopped_at_the_time_limit(chess_steps, monkeypatch):
    """Teeth for the time limit: a backend that stalls on one problem fails that problem ("time
    limit", its runtime the limit) and solves the next; one that ends its own process (as a crash
    would) fails that problem and the series goes on; daqp beside them is untouched."""
    import os
    import time

    from pbdqp.qp.solvers import REGISTRY
    from pbdqp.qp.solvers.qpsolvers_ import QpsolversBackend

    stall_on, crash_on = chess_steps[3][1], chess_steps[5][1]

    class Stalling(QpsolversBackend):
        def solve(self, problem, settings):
            if np.array_equal(problem.h, stall_on.h):  # (the backend is given the problem with its cost scaled)
                time.sleep(30)
            return super().solve(problem, settings)

    class Crashing(QpsolversBackend):
        def solve(self, problem, settings):
            if np.array_equal(problem.h, crash_on.h):
                os._exit(3)
            return super().solve(problem, settings)

    monkeypatch.setitem(REGISTRY, "stalling", lambda: Stalling("daqp"))
    monkeypatch.setitem(REGISTRY, "crashing", lambda: Crashing("daqp"))
    started = time.perf_counter()
    result = compare_solvers({"chess": chess_steps[:8]}, ["stalling", "crashing", "daqp"], progress=False, time_limit=0.5)
    assert time.perf_counter() - started < 20  # two stalls of 0.5 s, not two of 30 s
    for start in ("cold", "warm"):
        rows = {r["solver"]: [x for x in result.results if x["solver"] == r["solver"] and x["start"] == start] for r in result.results}
        assert [r["problem"] for r in rows["stalling"]] == [f"chess__{j + 1:04d}" for j in range(8)]
        assert [r["found"] for r in rows["stalling"]] == [j != 3 for j in range(8)]
        assert rows["stalling"][3]["status"] == "time limit: no answer within 0.5 s" and rows["stalling"][3]["runtime"] == 0.5
        assert [r["found"] for r in rows["crashing"]] == [j != 5 for j in range(8)]
        assert rows["crashing"][5]["status"] == "the backend ended its process (exit code 3)"
        assert all(r["found"] and r["error"] <= 1e-12 for r in rows["daqp"])


def test_without_fork_the_comparison_runs_in_process_and_says_so(chess_steps, monkeypatch):
    """Where a process cannot fork (Windows), the series run in the calling process without a time
    limit, with a warning saying so; the rows are those of the forked run."""
    import multiprocessing

    steps = {"chess": chess_steps[:5]}
    forked = compare_solvers(steps, ["daqp"], progress=False)
    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    with pytest.warns(UserWarning, match="without a time limit"):
        local = compare_solvers(steps, ["daqp"], progress=False)
    keys = ("problem", "solver", "start", "found", "error", "status")
    assert [tuple(r[k] for k in keys) for r in local.results] == [tuple(r[k] for k in keys) for r in forked.results]


def test_on_unconstrained_steps_every_backend_is_the_analytic_step(chess_steps):
    """Where no limit row is active at the reference, every QP backend's step equals the closed form
    −P⁻¹q (the analytic-vs-QP equivalence, a column of the table) to 1e-6 rad, osqp to 5e-5: ADMM
    stops on its residuals (1e-10 here), which the steps' conditioning turns into up to 2.3e-5 rad
    of u on this far start (measured 2026-12-24, the PCA keeping all of chess's x and y; 1.1e-6
    with one dimension of each dropped)."""
    result = compare_solvers({"chess": chess_steps}, ["daqp", "active_set", "proxqp", "osqp"], progress=False)
    free = [r for r in result.results if np.isfinite(r["analytic_error"])]
    assert len({r["problem"] for r in free}) >= 20  # most steps have no active row
    for r in free:
        assert r["analytic_error"] <= (5e-5 if r["solver"] == "osqp" else 1e-6), r["solver"]
    for r in result.summary():
        assert r["analytic"] <= (5e-5 if r["solver"] == "osqp" else 1e-6)


def test_the_problems_written_are_the_problems_compared(chess_steps, tmp_path):
    """problems/*.npz (qpsolvers' Problem.save) read back equal the controller's step problems and their
    daqp reference its step (1e-12)."""
    from pbdqp.benchmarking import read_problems, write_problems

    files = write_problems({"chess": chess_steps}, tmp_path)
    assert len(files) == len(chess_steps)
    (name, back), = read_problems(tmp_path).items()
    for (_, a, u), (_, b, v) in zip(chess_steps, back):
        scale = np.abs(np.diagonal(a.P)).max()  # written as pbdqp's Solver hands it to a backend
        np.testing.assert_allclose(b.P, a.P / scale, rtol=1e-15)
        np.testing.assert_allclose(b.q, a.q / scale, rtol=1e-15)
        np.testing.assert_array_equal(b.G, a.G)
        np.testing.assert_array_equal(b.h, a.h)
        np.testing.assert_allclose(v, u, atol=1e-12)  # the same minimiser
    with pytest.raises(ValueError, match="no .npz problems"):
        read_problems(tmp_path / "empty")


def test_qpbenchmark_reads_the_test_set_written(chess_steps, tmp_path):
    """Where qpbenchmark is installed (the bench extra; CI installs the test extra, so there it skips)."""
    from pbdqp.benchmarking import write_problems

    qpbenchmark = pytest.importorskip("qpbenchmark.benchmark")
    import subprocess
    import sys

    steps = {"chess": chess_steps[:30]}
    write_problems(steps, tmp_path)
    test_set = qpbenchmark.load_test_set(str(tmp_path / "pbdqp_steps.py"))
    assert len(list(test_set)) == 30
    ours = compare_solvers(steps, ["daqp", "proxqp"], progress=False)
    for solver in ("daqp", "proxqp"):
        run = subprocess.run([sys.executable, "pbdqp_steps.py", "run", "--solver", solver,
                              "--author", "pbdqp"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr[-2000:]
    with open(tmp_path / "results" / "qpbenchmark.csv") as fh:
        theirs = {(r["problem"], r["solver"]): r for r in csv.DictReader(fh) if r["settings"] == "default"}

    def success(r):  # qpbenchmark's "found and valid" at its default settings' tolerances (1.0 each)
        return str(r["found"]) == "True" and all(float(r[k]) < 1.0 for k in ("primal_residual", "dual_residual", "duality_gap"))

    for r in ours.results:
        if r["start"] == "cold":
            assert success(r) == success(theirs[(r["problem"], r["solver"])]), r  # joined on the problem's own name


def test_qpbenchmarks_settings_are_its_own(chess_steps, monkeypatch):
    """--settings: qpbenchmark's names only; without qpbenchmark only "default" runs (a clear error
    asks for the bench extra); with it, each settings' parameters and tolerances are qpbenchmark's,
    one table per settings."""
    from pbdqp.benchmarking import settings

    with pytest.raises(ValueError, match="unknown settings nosuch; qpbenchmark's are default, high_accuracy"):
        settings.check_settings(["nosuch"])
    monkeypatch.setattr(settings, "available", lambda: False)
    with pytest.raises(ValueError, match=r'the settings high_accuracy are qpbenchmark.s: pip install "pbdqp\[bench\]"'):
        settings.check_settings(["default", "high_accuracy"])
    assert settings.check_settings(None) == ["default"] and settings.backend_settings("osqp", "default") == {}
    assert settings.tolerances("default") is None
    monkeypatch.undo()
    test_set = pytest.importorskip("qpbenchmark.test_set")
    assert settings.tolerances("high_accuracy") == (1e-9, 1e-9, 1e-9)
    assert settings.backend_settings("osqp", "high_accuracy")["eps_abs"] == 1e-9
    assert settings.backend_settings("active_set", "high_accuracy") == {}  # pbdqp's own backend: its own settings
    result = compare_solvers({"chess": chess_steps[:10]}, ["daqp"], progress=False, settings=["default", "high_accuracy"])
    assert {r["settings"] for r in result.results} == {"default", "high_accuracy"} and len(result.results) == 2 * 2 * 10
    assert [r["valid"] for r in result.summary("high_accuracy")] == [1.0]
    assert test_set.TestSet  # the definitions come from here


def test_a_task_parameterized_skill_gives_its_steps_too():
    """`pbdqp solvers` on every taught task: chess_goal's skill needs its frames' poses (the scene's)."""
    from pbdqp.scenes.folders import grasp_points, nominal_frames

    task, skill = learned("chess_goal")
    centre = np.array(task.scene["object"]["position"], float)
    frames = nominal_frames(task.scene, centre)
    steps = step_problems(skill, task.robot, grasp_points(task.scene, centre, task.robot), frames=frames)
    assert len(steps) >= skill.T - 1 and all(p.G is not None for _, p, _ in steps)

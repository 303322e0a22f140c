"""The three experiments end to end (paper VII): teacher, Chess, Bucket, Sugar, maps, the command line."""

import json
from pathlib import Path
import re
import shutil
import subprocess
import sys

import pytest

from commands import run_cli  # in this process; the entry points themselves are tested below
from processes import python_env
from pbdqp.scenes import load


def test_cli_run_writes_results(tmp_path):
    proc = run_cli("run", "chess", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "theta" in proc.stdout and "D-1" in proc.stdout
    data = json.loads((tmp_path / "chess" / "results.json").read_text())
    assert data["task"] == "chess" and len(data["table2"]) == 4
    first = data["results"][0]
    for key in ("object_position", "H_mean", "grasp_distance", "object_final", "goal_distance", "limits_respected",
                "inside_demonstrated_range"):
        assert key in first
    assert any(not r["inside_demonstrated_range"] for r in data["results"])  # reported, not hidden
    assert all(r["limits_respected"] for r in data["results"])
    for fig in data["figures"]:
        assert (tmp_path / "chess" / fig).stat().st_size > 1000
    wrote = next(line for line in proc.stdout.splitlines() if line.startswith("wrote into "))
    written = sorted(p.name for p in (tmp_path / "chess").iterdir())
    assert all(name in wrote for name in written), (wrote, written)  # every file it wrote, said
    check_report_against_results((tmp_path / "chess" / "report.md").read_text(), data)


def markdown_tables(text: str) -> list[list[dict]]:
    """Every Markdown table of ``text``: its rows as {header: cell}."""
    tables, lines = [], text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|---") and not lines[i - 1].startswith("|"):
            split = lambda row: [c.strip() for c in row.strip().strip("|").split("|")]  # noqa: E731
            headers, rows = split(line), []
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                rows.append(dict(zip(headers, split(row))))
            tables.append(rows)
    return tables


def check_report_against_results(report: str, data: dict) -> None:
    """report.md's every number recomputed from results.json (and the scene's tolerance), every
    column explained under its table."""
    import re

    from pbdqp import scenes
    assert report.startswith(f"# pbdqp run {data['task']}")
    table2, reproductions = markdown_tables(report)
    assert [[r[h] for h in ("variable", "n", "T", "d-1", "D-1", "K")] for r in table2] == \
        [[str(row[k]) for k in ("variable", "n", "T", "d-1", "D-1", "K")] for row in data["table2"]]
    for header in list(table2[0]) + [h for h in reproductions[0] if h not in ("y [m]", "z [m]")]:
        assert f"\n- {header}: " in report, header  # explained
    ratios = data["constraint_ratios"]
    assert f"(step {ratios['grasp_step']} of 100, " in report
    assert f" is {ratios['hand_object_at_grasp']:.3g} of its average" in report and f" is {ratios['hand_at_end']:.3g} of its average" in report
    tol = scenes.load(data["task"]).scene["goal"].get("tolerance", 0.01)
    for row, r in zip(reproductions, data["results"], strict=True):
        assert [float(row[h]) for h in ("object x [m]", "y [m]", "z [m]")] == pytest.approx(r["object_position"][:3], abs=5e-5)
        assert float(row["mean H"]) == pytest.approx(r["H_mean"], rel=1e-3)
        grasp = [g for g in r["grasp_distance"].values() if g is not None]
        assert float(row["grasp err [mm]"]) == pytest.approx(1e3 * max(grasp), abs=0.05)
        assert row["grasp ok"] == ("yes" if max(grasp) <= tol else "no")
        goal = 1e3 * max(r["goal_distance"].values())
        assert float(row["goal err [mm]"]) == pytest.approx(goal, abs=0.05) and row["goal ok"] == ("yes" if goal <= 1e3 * tol else "no")
        assert row["limits ok"] == ("yes" if r["limits_respected"] else "no") and row["reached"].startswith("yes" if r["reached"] else "no")
        assert float(row["delay [s]"]) == pytest.approx(r.get("delay", 0.0), abs=5e-3)
        times = [e["times"] for e in (r["extrapolation"] or {}).values()]
        assert row["outside"] == (f"{max(times):.1f}×" if times else "-")
        assert re.fullmatch(r"[-yesno ()a-z]+", row["reached"])


def test_cli_sugar_reports_the_selected_arm(tmp_path):
    proc = run_cli("run", "sugar_right", "--out", str(tmp_path), "--object", "0.1", "-0.03", "-0.05")
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "sugar_right" / "results.json").read_text())
    assert data["results"][0]["selected_arm"] == "right"


@pytest.mark.parametrize("args, words", [
    (("run", "dance"), "unknown task 'dance'"),
    (("run", "chess", "--object", "0.1", "x", "0"), "invalid float value"),
    (("run", "chess", "--solver", "analytic"), "joint limits need a QP solver"),
    (("run", "chess", "--out", "/proc/pbdqp"), "cannot write to output folder"),
    (("map", "chess", "--grid", "100000000"), "choose a smaller grid"),
    (("run", "chess", "--object", "nan", "0", "0"), "--object takes three finite numbers X Y Z (metres), got nan 0 0"),
    (("run", "chess", "--object", "0.1", "0", "0", "--frame", "goal", "1", "2", "3"), "--frame goal: task 'chess' has no task frames"),
    (("run", "chess_goal", "--object", "0.1", "0", "0", "--frame", "nosuch", "1", "2", "3"), "has no frame 'nosuch'; its frames are goal"),
    (("import", "x", "/nonexistent/dir", "--robot", str(Path(__file__).resolve().parents[1] / "robots" / "hoap2.urdf"), "--hands", "r_hand",
      "--tasks", "/nonexistent/tasks"),
     "/nonexistent/dir: no such file or folder"),  # one line: no progress bar drawn before it
])
def test_cli_errors_are_one_line(args, words):
    proc = run_cli(*args)
    assert proc.returncode == 2
    assert words in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_cli_says_when_the_object_is_out_of_reach(tmp_path):
    far = run_cli("run", "chess", "--object", "0.6", "-0.6", "0.2", "--out", str(tmp_path))
    assert far.returncode == 0, far.stderr
    lines = [line for line in far.stderr.splitlines() if "out of reach" in line]
    assert len(lines) == 1 and "reach of 0.359 m" in lines[0]
    result = json.loads((tmp_path / "chess" / "results.json").read_text())["results"][0]
    assert result["reachable"] is False and result["object_moved"] == {"r_hand": False}
    assert result["object_final"]["r_hand"] == [0.6, -0.6, 0.2]  # the piece stays where it is
    # the outcome is honest: outside the demonstrations, and not reached; the table says so
    assert result["extrapolated"] is True and result["extrapolation"]["object"]["outside"] > 0.5
    assert result["reached"] is False
    header = next(line for line in far.stdout.splitlines() if "reached" in line and "outside" in line)
    row = next(line for line in far.stdout.splitlines() if line.split()[:3] == ["0.6", "-0.6", "0.2"])
    assert header.split()[-4:] == ["reached", "delay", "[s]", "outside"]  # no arm column: not a paired task
    assert row.split()[-4:-2] == ["no", "(grasp)"]  # the hand never got there, and the moment is named
    # waiting could not bring the hand closer: the phase went on within half the skill's 3.97 s more
    assert 0.0 < float(row.split()[-2]) < 0.5 * 3.97
    said = next(line for line in far.stdout.splitlines() if line.startswith("not reached (0.6, -0.6, 0.2): missed "))
    assert "the grasp at step 40 (1.60 s): hand r_hand from the object" in said and "did not finish" not in said
    assert row.split()[-1].endswith("×")
    assert far.stdout.count("\n- limits ok: every posture within the URDF's position limits") == 1
    assert "\n- arm: " not in far.stdout and "clearance" not in far.stdout  # only the columns printed are explained


def test_millimetres_typed_for_metres_are_refused_and_nothing_is_written(tmp_path):
    """An object 150 m away (millimetres typed for metres) is refused up front, naming the distance,
    the reach and the unit; no output folder is left behind."""
    proc = run_cli("run", "chess", "--object", "130", "-70", "-50", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert re.search(r"the object at \(130, -70, -50\): the point \([-\d., ]+\) for hand 'r_hand' is 15\d\.\d m from the base "
                     r"of its chain, 4\d\d× its reach of 0\.359 m", proc.stderr), proc.stderr
    assert "positions are in metres (millimetres typed?)" in proc.stderr
    assert not (tmp_path / "out" / "chess").exists()


def test_the_shipped_positions_are_in_reach(tmp_path):
    near = run_cli("run", "chess", "--out", str(tmp_path / "near"))  # the shipped test positions
    assert near.returncode == 0 and "out of reach" not in near.stderr
    results = json.loads((tmp_path / "near" / "chess" / "results.json").read_text())["results"]
    assert all(r["reachable"] for r in results)
    centre = results[0]  # the demonstrated centre comes first: inside, and reached
    assert centre["extrapolated"] is False and centre["reached"] is True and centre["diverged"] is None


def test_two_concurrent_runs_leave_readable_files(tmp_path):
    from pbdqp import Skill

    procs = [subprocess.Popen([sys.executable, "-m", "pbdqp", "run", "chess", "--out", str(tmp_path), "--force"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=python_env()) for _ in range(2)]
    for proc in procs:
        assert proc.wait(timeout=300) == 0, proc.stderr.read()
    json.loads((tmp_path / "chess" / "results.json").read_text())
    assert Skill.load(tmp_path / "chess" / "skill.npz").T == 100


def test_cli_refuses_to_overwrite_another_tasks_results(tmp_path):
    (tmp_path / "chess").mkdir()
    (tmp_path / "chess" / "results.json").write_text(json.dumps({"task": "bucket"}))
    proc = run_cli("run", "chess", "--out", str(tmp_path))
    assert proc.returncode == 2 and "holds results of task 'bucket'" in proc.stderr


def test_cli_help_for_every_subcommand():
    for sub in ("teach", "run", "map", "view", "import"):
        proc = run_cli(sub, "--help")
        assert proc.returncode == 0 and "usage" in proc.stdout


def test_the_installed_command_starts():
    """The console script that `pip install` writes (its own process: the entry point, not main())."""
    script = shutil.which("pbdqp")
    if script is None:
        pytest.skip("pbdqp is not installed in this environment (pip install .)")
    proc = subprocess.run([script, "run", "--help"], capture_output=True, text=True, timeout=300, env=python_env())
    assert proc.returncode == 0 and "usage: pbdqp run" in proc.stdout, proc.stderr


def background_compiles(cache) -> list[int]:
    """The pids of the ``python -m pbdqp compile`` processes running with NUMBA_CACHE_DIR ``cache``
    (read from /proc: their command line and environment)."""
    import os
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                argv = fh.read().split(b"\0")
            with open(f"/proc/{entry}/environ", "rb") as fh:
                environ = fh.read().split(b"\0")
        except OSError:  # ended meanwhile, or not ours to read
            continue
        if argv[1:4] == [b"-m", b"pbdqp", b"compile"] and f"NUMBA_CACHE_DIR={cache}".encode() in environ:
            found.append(int(entry))
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the background process's command line in /proc")
def test_a_first_run_does_not_wait_for_the_kernels_compile(tmp_path):
    """An installation's first `pbdqp run` (numba's cache empty: NUMBA_CACHE_DIR a new folder) says
    that the kernel is not compiled yet, reproduces in numpy (results.json's engine) with the moments
    met, and leaves `pbdqp compile` compiling the kernel in a process of its own (found by its command
    line and cache folder, and stopped here: its compile is an installation's first, 20–45 s of a
    core), or, on a machine so busy that it finished before the run did, has written the rollout
    kernel into the cache. That process compiles through reproduce(), whose kernel call holds the
    compile lock, so that every other process waits for its cache instead of compiling too
    (tests/control/test_cache_lock.py: a second holder waits for the first); the test no longer
    waits here for it to reach that call (10–20 s of the suite's time, nothing the test showed more),
    and stops it as soon as it is found, while the run goes on (it held the core the other tests
    run on for the rest of the run)."""
    import os
    import signal
    import time

    def stop(pids):
        for pid in pids:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:  # it ended meanwhile
                pass

    cache = tmp_path / "numba"
    env = {**python_env(), "NUMBA_CACHE_DIR": str(cache)}
    seen = set()
    with open(tmp_path / "stdout.txt", "w") as out, open(tmp_path / "stderr.txt", "w") as err:
        run = subprocess.Popen([sys.executable, "-m", "pbdqp", "run", "chess", "--object", "0.13", "-0.07", "-0.05", "--out", "out"],
                               cwd=tmp_path, env=env, stdout=out, stderr=err, text=True)
        deadline = time.monotonic() + 300
        while run.poll() is None and time.monotonic() < deadline:
            found = background_compiles(cache)
            seen.update(found)
            stop(found)
            time.sleep(0.2)
        returncode = run.wait(timeout=max(1.0, deadline - time.monotonic()))
    found = background_compiles(cache)  # started at the run's very end
    seen.update(found)
    stop(found)
    stderr = (tmp_path / "stderr.txt").read_text()
    assert returncode == 0, stderr
    assert "this run steps in numpy" in stderr and "compiles the kernel in the background" in stderr
    payload = json.loads((tmp_path / "out" / "chess" / "results.json").read_text())
    assert payload["engine"] == ["python"] and payload["results"][0]["reached"]
    assert len(seen) == 1 or list(cache.rglob("rollout.rollout_serial-*.nbi")), "no process compiles the kernel in the background"


def test_cli_with_a_users_own_task_folder(tmp_path):
    root = tmp_path / "mytasks"
    shutil.copytree(load("sugar_right").path, root / "reach")
    scene = (root / "reach" / "scene.toml").read_text()
    scene = scene.replace('name = "sugar_right"', 'name = "reach"').replace('pair = "sugar_left"', "").replace("n_demos = 4", "n_demos = 3")
    (root / "reach" / "scene.toml").write_text(scene)
    (root / "reach" / "demos.npz").unlink()
    proc = run_cli("run", "reach", "--tasks", str(root), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "pbdqp teach reach" in proc.stderr
    assert run_cli("teach", "reach", "--tasks", str(root)).returncode == 0
    assert load("reach", root=root).demos.n == 3
    proc = run_cli("run", "reach", "--tasks", str(root), "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "out" / "reach" / "results.json").read_text())["task"] == "reach"


def test_cli_run_keeps_clear_of_the_scenes_obstacles(tmp_path):
    """panda_wall: the scene's wall is avoided by default (clearance ≥ 1 cm on the URDF's meshes
    in the table and results.json); --no-obstacles drives through it (negative clearance)."""
    proc = run_cli("run", "panda_wall", "--out", str(tmp_path / "kept"), "--object", "0.5", "0", "0.1")
    assert proc.returncode == 0, proc.stderr
    assert "clearance [mm]" in proc.stdout
    payload = json.loads((tmp_path / "kept" / "panda_wall" / "results.json").read_text())
    assert payload["obstacles_avoided"] and payload["obstacles"][0]["shape"] == "box"
    assert payload["results"][0]["clearance"] >= 0.01 and payload["results"][0]["goal_reached"]
    assert "detour" not in payload["results"][0]  # nothing blocks it: the greedy motion, unchanged
    proc = run_cli("run", "panda_wall", "--out", str(tmp_path / "free"), "--object", "0.5", "0", "0.1", "--no-obstacles")
    payload = json.loads((tmp_path / "free" / "panda_wall" / "results.json").read_text())
    assert not payload["obstacles_avoided"] and payload["results"][0]["clearance"] < 0


def test_cli_run_goes_round_a_wall_that_blocks_the_learned_motion(tmp_path):
    """A copy of panda_wall whose wall stands across the transport, 20 cm tall: the greedy
    reproduction is blocked, `pbdqp run` says so on stderr, plans a detour and meets every moment
    ("yes (detour)", results.json's "detour"), clear of the wall on the URDF's meshes; with
    --no-detour it stops at the wall and says blocked; with --slide it slides over it by itself (no
    detour). The shipped panda_wall needs none."""
    root = tmp_path / "tasks"
    shutil.copytree(Path(__file__).parent.parent / "tasks" / "panda_wall", root / "panda_tall")
    scene = root / "panda_tall" / "scene.toml"
    text = scene.read_text().replace('name = "panda_wall"', 'name = "panda_tall"')
    text = text.replace("position = [0.45, 0.13, 0.07]", "position = [0.43, 0.17, 0.10]").replace(
        "size = [0.40, 0.02, 0.14]", "size = [0.40, 0.02, 0.20]")
    scene.write_text(text)
    where = ("--object", "0.5", "0", "0.1")
    proc = run_cli("run", "panda_tall", "--tasks", root, "--out", tmp_path / "round", *where)
    assert proc.returncode == 0, proc.stderr
    assert "blocked by the obstacle 'wall'" in proc.stderr and "detour planned by RRTConnect" in proc.stderr
    result = json.loads((tmp_path / "round" / "panda_tall" / "results.json").read_text())["results"][0]
    assert result["reached"] and result["detour"]["planned"] and "greedy_blocked" in result["detour"]
    assert "yes (detour)" in proc.stdout and result["clearance"] >= 0.01
    proc = run_cli("run", "panda_tall", "--tasks", root, "--out", tmp_path / "stopped", "--no-detour", *where)
    result = json.loads((tmp_path / "stopped" / "panda_tall" / "results.json").read_text())["results"][0]
    assert not result["reached"] and result["blocked"] and "detour" not in result and "no (blocked)" in proc.stdout
    # --slide: the greedy step slides over the wall by itself, nothing to plan
    proc = run_cli("run", "panda_tall", "--tasks", root, "--out", tmp_path / "slid", "--slide", "--no-detour", *where)
    payload = json.loads((tmp_path / "slid" / "panda_tall" / "results.json").read_text())
    result = payload["results"][0]
    assert payload["sliding"] and result["reached"] and not result["blocked"] and "detour" not in result
    assert result["clearance"] >= 0.01 and "detour" not in proc.stderr

"""README stays true: its tour runs as written; the shipped demonstrations are what the teacher records."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from pbdqp import Robot
from pbdqp.scenes import load, teach_task

from learned import learning_shared

README = Path(__file__).resolve().parents[1] / "README.md"


GETTING_STARTED = README.parent / "docs" / "getting-started.md"


def _speeds(rep):
    """Largest joint speed per joint of a reproduction (n_joints,), rad/s."""
    return np.abs(np.diff(rep.theta, axis=0) / np.diff(rep.t)[:, None]).max(axis=0)


#: what each commented line of README's and getting-started's snippets says, checked against what the
#: call returned: (a piece of the line, check(namespace, what the line printed))
CLAIMS = [
    ("Robot.hoap2()", lambda ns, out: ns["robot"].urdf_path.parts[-2:] == ("robots", "hoap2.urdf")),
    ('scenes.load("chess")', lambda ns, out: ns["task"].path.name == "chess"
     and (ns["task"].path / "scene.toml").exists() and ns["task"].demos_path.exists()),
    # DTW → PCA (98 %) → GMM by BIC: every variable keeps ≥ 98 % of its variance, K is BIC's minimum
    ("pbdqp.learn(task.demos)", lambda ns, out: all(
        m.pca.explained[m.n_latent - 1] >= 0.98 and m.n_components == min(m.bic_scores, key=m.bic_scores.get)
        for m in ns["skill"].models.values())),
    ("print(skill.table())", lambda ns, out: all(
        str(row[0]) in out and f"{row[-1]}" in out for row in ns["skill"].table())),
    # the joint-space QP within the robot's joint, velocity and acceleration limits
    ("rep = pbdqp.reproduce(skill, robot, o)  ", lambda ns, out: ns["rep"].space == "joint"
     and (ns["rep"].theta >= ns["robot"].lower - 1e-9).all() and (ns["rep"].theta <= ns["robot"].upper + 1e-9).all()
     and (_speeds(ns["rep"]) <= ns["robot"].max_velocity * (1 + 1e-6)).all()),
    ("print(rep.H_mean)", lambda ns, out: np.isclose(float(out), np.mean(ns["rep"].H))),
    ("print(rep.reached, rep.extrapolated)", lambda ns, out: out.split() == [str(ns["rep"].reached), str(ns["rep"].extrapolated)]
     and isinstance(ns["rep"].reached, bool)),
    ("print(rep.missed)", lambda ns, out: out == "None" and ns["rep"].reached
     or out.startswith("missed") and not ns["rep"].reached),
    ('space="latent", limits=False)', lambda ns, out: ns["paper"].space == "latent" and ns["paper"].solver == "analytic"),
    ("theta0=robot.rest)", lambda ns, out: np.array_equal(ns["rep"].theta[0], ns["robot"].rest)),
    ("VelocityLimits(1.0)])", lambda ns, out: (_speeds(ns["rep"]) <= 1.0 + 1e-6).all()
     and ns["rep"].x[:, 2].min() >= -0.06 - 2e-3),  # the half-space linearised: within 2 mm (the how-to's bound)
    ("reproduce_batch(", lambda ns, out: ns["batch"].theta.shape[0] == 50 and ns["batch"].theta.shape[1] >= ns["skill"].T),
    ('method="qp")', lambda ns, out: ns["best"].stats["H_total"] <= ns["best"].stats["H_greedy"] * (1 + 1e-9)),
    ("controller.step_problem(", lambda ns, out: type(ns["state"]).__name__ == "StepState"
     and type(ns["problem"]).__name__ == "Problem" and ns["state"].j == 1),
    ("dt=0.04)   # .delta;", lambda ns, out: np.linalg.norm(ns["robot"].hands(ns["step"].theta)[:3] - ns["hand"].target.translation)
     < 1e-3 and type(ns["step"].problem).__name__ == "Problem"),  # one Gauss–Newton step: within a millimetre
    ('save_html("playback.html")', lambda ns, out: Path("playback.html").stat().st_size > 100_000),
    ("col.clearances(", lambda ns, out: 0.0 <= ns["_"] < 0.1),
]


def _run_snippets(path):
    """Run every python block of ``path`` statement by statement (one namespace), and check each
    commented claim of CLAIMS found in it; returns the claims checked."""
    import ast
    import contextlib
    import io

    namespace, checked = {}, []
    for block in re.findall(r"```python\n(.*?)```", path.read_text(), re.S):
        lines = block.splitlines()
        for node in ast.parse(block).body:
            source = "\n".join(lines[node.lineno - 1:node.end_lineno])
            printed = io.StringIO()
            with contextlib.redirect_stdout(printed):
                if isinstance(node, ast.Expr):  # a bare expression's value, as a console shows it
                    namespace["_"] = eval(compile(ast.Expression(node.value), path.name, "eval"), namespace)
                else:
                    exec(compile(ast.Module([node], []), path.name, "exec"), namespace)
            for piece, check in CLAIMS:
                if piece in source:
                    assert check(namespace, printed.getvalue().strip()), f"{path.name}: the comment of {source!r} is not what it returns"
                    checked.append(piece)
    return checked


@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_readme_tour_runs_and_its_comments_are_what_the_calls_return(tmp_path, monkeypatch):
    """README's python blocks run as written, and every commented line's claim is checked against
    what the call returned (CLAIMS); getting-started's first script is README's opening, checked the same.
    (The shipped tasks' demonstrations are learned once per test process: :func:`learned.learning_shared`.)"""
    monkeypatch.chdir(tmp_path)
    with learning_shared():
        checked = _run_snippets(README)
        assert sorted(set(checked)) == sorted(piece for piece, _ in CLAIMS), "every claim is checked on README"
        assert set(_run_snippets(GETTING_STARTED)) >= {"pbdqp.learn(task.demos)", "print(rep.H_mean)",
                                                        "rep = pbdqp.reproduce(skill, robot, o)  "}


def test_readme_commands_are_the_ci_commands():
    text = README.read_text()
    assert 'pip install . && pbdqp run chess' in text
    assert 'pip install ".[test]" && python -m pytest -q' in text
    ci = (README.parent / ".ci" / "run").read_text()
    assert 'pip install ".[test]" && python -m pytest -q' in ci


def test_shipped_demonstrations_are_reproduced_by_the_teacher(tmp_path):
    """`pbdqp teach chess` regenerates tasks/chess/demos.npz (a user's task folder works the same):
    exactly up to round-off (1e-12: another CPU's vector units give other last bits, measured 1e-15)."""
    shipped = load("chess")
    root = tmp_path / "tasks"
    shutil.copytree(shipped.path, root / "chess")
    (root / "chess" / "demos.npz").unlink()
    demos = teach_task("chess", Robot.hoap2(), root=root)
    again = load("chess", root=root).demos
    for k in ("t", "theta", "x", "h", "objects"):
        np.testing.assert_allclose(getattr(demos, k), getattr(shipped.demos, k), rtol=0, atol=1e-12)
        np.testing.assert_allclose(getattr(again, k), getattr(shipped.demos, k), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(demos.h, shipped.demos.h)


def test_every_public_name_is_in_the_api_reference():
    import pbdqp

    api = (README.parent / "docs" / "api.rst").read_text()
    documented = set(re.findall(r"^\.\. auto(?:class|function|module):: ([\w.]+)", api, re.M))
    for name in pbdqp.__all__:
        if name == "__version__":
            continue
        assert f"pbdqp.{name}" in documented, name


def test_version_comes_from_the_package_metadata():
    import importlib.metadata

    import pbdqp

    assert pbdqp.__version__ == importlib.metadata.version("pbdqp")


def readme_script():
    """benchmarks/readme.py as a module (it is a script, not part of the package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_script", README.parent / "benchmarks" / "readme.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_benchmarks_are_the_scripts_output():
    """README's benchmark section is its one table as benchmarks/readme.py joins it from the
    scripts' outputs on the documentation's benchmark page (so a hand-edited number in either
    breaks the equality), with each script's machine and date line and rerun line."""
    module = readme_script()
    readme = README.read_text()
    section = readme[readme.index(module.BEGIN) + len(module.BEGIN):readme.index(module.END)].strip()
    kept = module.kept_parts()
    outputs = {script: module.output_of(kept[script]) for script, _ in module.README_TABLE}
    assert section == module.joined_table(outputs)
    machine_line = re.compile(r"(?m)^(machine: )?.+, \d+ cores, Python \d+\.\d+\.\d+, \d{4}-\d{2}-\d{2}")
    assert len(machine_line.findall(section)) == len(module.README_TABLE)
    for script, _ in module.README_TABLE:
        assert f"Rerun: python benchmarks/{script}" in section, script
    assert section.count("\n|--") == 1  # one table


def test_every_part_of_the_benchmark_page_is_a_script_readme_py_reruns():
    """The benchmark page's parts are exactly benchmarks/readme.py's scripts, in its order (a part
    the script does not know of would be dropped by a partial rerun: the detour's was, once)."""
    module = readme_script()
    page = (README.parent / "docs" / "benchmarks.md").read_text()
    body = page[page.index(module.BEGIN):page.index(module.END)]
    titles = [chunk.split("\n", 1)[0] for chunk in body.split("\n## ")[1:]]
    assert titles == [title for title, _ in module.SCRIPTS]
    for _, script in module.SCRIPTS:
        assert (README.parent / "benchmarks" / script).is_file(), script

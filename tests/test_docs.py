"""README stays true: its tour runs as written; the shipped demonstrations are what the teacher records."""

import re
import shutil
from pathlib import Path

import numpy as np

from pbdqp import Robot
from pbdqp.scenes import load, teach_task

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_tour_runs(tmp_path, monkeypatch):
    code = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert code, "README has a python tour"
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(code[0], "README.md", "exec"), namespace)
    assert (tmp_path / "playback.html").stat().st_size > 100_000
    assert namespace["batch"].theta.shape[0] == 50
    assert namespace["best"].stats["H_total"] <= namespace["best"].stats["H_greedy"] * (1 + 1e-9)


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


def test_readme_benchmarks_are_the_scripts_output():
    """README's benchmark and safety sections hold each script's output as benchmarks/readme.py
    wrote it into the documentation's benchmark page (so a hand-edited number in either breaks the
    equality), each with the machine and date line and the rerun line its script prints."""
    readme, page = README.read_text(), (README.parent / "docs" / "benchmarks.md").read_text()
    machine_line = re.compile(r"(?m)^(machine: )?.+, \d+ cores, Python \d+\.\d+\.\d+, \d{4}-\d{2}-\d{2}")
    found = 0
    for begin, end in (("<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"), ("<!-- safety:begin -->", "<!-- safety:end -->")):
        section = readme[readme.index(begin) + len(begin):readme.index(end)]
        for script, output in re.findall(r"`python benchmarks/(\w+\.py)`:\n\n(.*?)(?=\n`python benchmarks/|\Z)", section, re.S):
            output = output.strip()
            assert machine_line.search(output), script
            assert f"Rerun: python benchmarks/{script}" in output, script
            assert f"`python benchmarks/{script}`:\n\n{output}\n" in page, f"{script}: README differs from docs/benchmarks.md"
            found += 1
    assert found >= 3

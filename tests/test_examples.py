"""Every example runs as `python examples/NAME.py` would run it and prints what its docstring promises.

Each runs in the test's own process as the interpreter runs a script (``runpy.run_path`` as
``__main__``, its arguments in sys.argv, its folder first on sys.path, a fresh working folder):
a subprocess would add an interpreter start, pbdqp's import and the kernels' cache load (2–3 s
each) and nothing the example's output could show; the installed entry points are tested in
tests/test_cli.py. A task's demonstrations are learned once per test process
(:func:`learned.learning_shared`): the examples learn the shipped tasks other tests learn too.
"""

import contextlib
import io
import re
import runpy
import sys
from pathlib import Path

import pytest

from learned import learning_shared

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# per example: its arguments and what its output must show (numbers checked, not just printed)
CASES = {
    "your_robot.py": ([], r"grasp (\d+\.\d) mm, goal (\d+\.\d) mm, limits respected: True", 10.0),
    "recorded_demonstrations.py": ([], r"median (\d+\.\d) mm, worst (\d+\.\d) mm", 20.0),
    "constraints.py": ([], r"\+ 1 rad/s, hand above z = -0.048 +outside the limits by 0\.0000 rad, fastest joint (1\.00) rad/s", 1.001),
    "task_frames.py": ([], r"the piece ends (\d+\.\d) mm from it", 10.0),
    "orientation.py": ([], r"grasp (\d+\.\d) mm from the cube, gripper (\d+\.\d+)° from pointing down", 10.0),
    "cost_map.py": (["--grid", "8"], r"boundary at y = ([+-]\d+\.\d) mm", 30.0),
    "task_qp.py": (["--robot", "panda", "--seconds", "2"], r"median (\d+\.\d) mm, worst (\d+\.\d) mm from the moving target; "
                   r"fastest joint at (\d\.\d\d) of its velocity limit", 3.0),
    "mujoco_chess.py": (["--positions", "1"], r"\|\s+(\d+\.\d) / (\d+\.\d)\s+\|\s+(\d+\.\d) \|", 10.0),
}


def test_every_example_is_tested():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(CASES)


def run_example(name: str, args: list, cwd: Path) -> str:
    """``python examples/NAME ARGS`` in this process, in folder ``cwd``: what it printed."""
    path = EXAMPLES / name
    out = io.StringIO()
    with contextlib.chdir(cwd), contextlib.redirect_stdout(out), pytest.MonkeyPatch.context() as patch, learning_shared():
        patch.setattr(sys, "argv", [str(path), *args])
        patch.setattr(sys, "path", [str(EXAMPLES), *sys.path])
        try:
            runpy.run_path(str(path), run_name="__main__")
        except SystemExit as exc:  # an example that ends with sys.exit(0) ran through
            assert exc.code in (None, 0), f"{name} exited with {exc.code}"
    return out.getvalue()


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.filterwarnings("ignore::pbdqp.DivergenceWarning")  # expected: a hand held off its learned relation
@pytest.mark.filterwarnings("ignore::pbdqp.ExtrapolationWarning")  # expected: contexts or starts outside the demonstrations
def test_example_runs(name, tmp_path):
    args, pattern, bound = CASES[name]
    printed = run_example(name, args, tmp_path)
    match = re.search(pattern, printed)
    assert match, printed
    if bound is not None:  # every number it reports is within the bound (mm, or rad/s)
        assert all(abs(float(g)) <= bound for g in match.groups()), match.group(0)

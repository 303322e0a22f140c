"""Every example runs as `python examples/NAME.py` and prints what its docstring promises."""

import re
import subprocess
import sys
from pathlib import Path

import pytest
from processes import python_env

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# per example: its arguments and what its output must show (numbers checked, not just printed)
CASES = {
    "your_robot.py": ([], r"grasp (\d+\.\d) mm, goal (\d+\.\d) mm, limits respected: True", 10.0),
    "recorded_demonstrations.py": ([], r"median (\d+\.\d) mm, worst (\d+\.\d) mm", 20.0),
    "constraints.py": ([], r"\+ 1 rad/s, hand above z = -0.048 +outside the limits by 0\.0000 rad, fastest joint (1\.00) rad/s", 1.001),
    "task_frames.py": ([], r"the piece ends (\d+\.\d) mm from it", 10.0),
    "orientation.py": ([], r"grasp (\d+\.\d) mm from the cube, gripper (\d+\.\d+)° from pointing down", 10.0),
    "cost_map.py": (["--grid", "8"], r"boundary at y = ([+-]\d+\.\d) mm", 30.0),
    "mujoco_chess.py": (["--positions", "1"], r"\|\s+(\d+\.\d) / (\d+\.\d)\s+\|\s+(\d+\.\d) \|", 10.0),
}


def test_every_example_is_tested():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_example_runs(name, tmp_path):
    args, pattern, bound = CASES[name]
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, cwd=tmp_path,
                          timeout=600, env=python_env())
    assert proc.returncode == 0, proc.stderr
    match = re.search(pattern, proc.stdout)
    assert match, proc.stdout
    if bound is not None:  # every number it reports is within the bound (mm, or rad/s)
        assert all(abs(float(g)) <= bound for g in match.groups()), match.group(0)

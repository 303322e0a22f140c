"""The how-tos' code runs as written, in order in one namespace, and what it prints holds against
what the objects it made say (docs/howto/task-qp.md)."""

import contextlib
import io
import re
from pathlib import Path

import numpy as np

HOWTO = Path(__file__).resolve().parents[1] / "docs" / "howto"


def run_blocks(name: str):
    """(namespace, printed text of each ```python block) of how-to ``name``, run in order."""
    blocks = re.findall(r"```python\n(.*?)```", (HOWTO / name).read_text(), re.S)
    ns, printed = {}, []
    for block in blocks:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(block, f"{name} block {len(printed) + 1}", "exec"), ns)
        printed.append(out.getvalue())
    return ns, printed


def test_build_a_task_qp():
    ns, printed = run_blocks("task-qp.md")
    assert len(printed) == 4
    # tracking: the tool at its target, as printed and as commented
    ur5 = ns["ur5"]
    target = ur5.hands(np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])) + [0.10, 0.05, -0.10]
    assert np.linalg.norm(ur5.hands(ns["step"].theta) - target) < 1.5e-4
    assert re.fullmatch(r"0\.1 mm from the target\n", printed[0])
    # once per tick, compiled: the same tracking
    assert ns["loop"].engine == "numba" and printed[1] == "numba 0.1 mm\n"
    # the barrier: each step keeps about 1 − γ = 0.7 of the margin left, never through the plane
    margins = np.array(ns["margins"])
    assert (margins > 0).all() and np.all(np.abs(margins[1:] / margins[:-1] - 0.7) < 0.03)
    assert printed[2].strip() == " → ".join(f"{m:.0f}" for m in margins) + " mm above the plane" == \
        "35 → 25 → 17 → 12 → 8 mm above the plane"
    # two frames and one's own: the hands 80 % as far apart, the right hand 2 cm higher
    hoap2, theta = ns["hoap2"], ns["theta"]
    x = hoap2.hands(theta)
    assert abs(np.linalg.norm(x[:3] - x[3:]) / ns["gap0"] - 0.8) < 0.01
    assert abs(x[2] - ns["z0"] - 0.02) < 5e-4
    assert printed[3].strip() == "hands 196 mm apart (were 245), right hand 20.0 mm higher"

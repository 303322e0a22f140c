"""Run every benchmark script and write their output into the documentation's benchmark page and
README.md's headline table.

Run: python benchmarks/readme.py   (several minutes; the bench extra gives the peers)

docs/benchmarks.md and README.md hold a section between the lines ``<!-- benchmarks:begin -->``
and ``<!-- benchmarks:end -->``; this script replaces the page's with every script's own output
(its tables and the line saying how to rerun it) and README's with the first script's (the step
beside pink and placo), so that no number in either is typed by hand.
"""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
README = HERE.parent / "README.md"
PAGE = HERE.parent / "docs" / "benchmarks.md"
SCRIPTS = [
    ("One controller step, beside pink and placo (same robot, same constraints)", "solvers.py"),
    ("Cost maps: 2500 contexts × 100 steps", "maps.py"),
    ("The whole command", "cli.py"),
    ("Learning", "learning.py"),
    ("Kinematics", "kinematics.py"),
    ("Whole-horizon optimisation", "horizon.py"),
    ("The PCA rule on small and large robots", "pca_rule.py"),
    ("GMR output covariance: moment matching vs the paper's β²", "gmr_rules.py"),
    ("Task frames: task-parameterized skills beside the paper's model", "task_frames.py"),
    ("Hands held in orientation: the gripper's pose beside position only", "orientation.py"),
    ("Importing recorded demonstrations", "recordings.py"),
]
BEGIN, END = "<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"


def replace_section(path: Path, body: str) -> None:
    text = path.read_text()
    start, stop = text.index(BEGIN), text.index(END) + len(END)
    path.write_text(text[:start] + body + text[stop:])


def main():
    parts, outputs = [BEGIN, ""], []
    for title, script in SCRIPTS:
        print(f"running {script} ...", file=sys.stderr, flush=True)
        proc = subprocess.run([sys.executable, script], cwd=HERE, capture_output=True, text=True, check=True)
        outputs.append(proc.stdout.strip())
        parts += [f"## {title}", "", f"`python benchmarks/{script}`:", "", proc.stdout.strip(), ""]
    parts.append(END)
    replace_section(PAGE, "\n".join(parts))
    replace_section(README, "\n".join([BEGIN, "", f"`python benchmarks/{SCRIPTS[0][1]}`:", "", outputs[0], "", END]))
    print(f"wrote the benchmark sections of {PAGE} and {README}", file=sys.stderr)


if __name__ == "__main__":
    main()

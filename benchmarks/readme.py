"""Run every benchmark script and write their output into README.md's benchmark section.

Run: python benchmarks/readme.py   (several minutes; the bench extra gives the peers)

README.md holds the section between the lines ``<!-- benchmarks:begin -->`` and
``<!-- benchmarks:end -->``; this script replaces it with each script's own output (its tables and
the line saying how to rerun it), so that no number there is typed by hand.
"""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
README = HERE.parent / "README.md"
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
]
BEGIN, END = "<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"


def main():
    parts = [BEGIN, ""]
    for title, script in SCRIPTS:
        print(f"running {script} ...", file=sys.stderr, flush=True)
        proc = subprocess.run([sys.executable, script], cwd=HERE, capture_output=True, text=True, check=True)
        parts += [f"### {title}", "", f"`python benchmarks/{script}`:", "", proc.stdout.strip(), ""]
    parts.append(END)
    text = README.read_text()
    start, stop = text.index(BEGIN), text.index(END) + len(END)
    README.write_text(text[:start] + "\n".join(parts) + text[stop:])
    print(f"wrote the benchmark section of {README}", file=sys.stderr)


if __name__ == "__main__":
    main()

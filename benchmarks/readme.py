"""Run every benchmark script and write their output into the documentation's benchmark page and
README.md's one table.

Run: python benchmarks/readme.py   (several minutes; the bench extra gives the peers)
     python benchmarks/readme.py limits.py default_controller.py   (only these; the other sections stay)

docs/benchmarks.md and README.md hold a section between the lines ``<!-- benchmarks:begin -->``
and ``<!-- benchmarks:end -->``; this script replaces the page's with every script's own output
(its tables and the line saying how to rerun it), one ``## title`` part per script, and README's
with the head of README_SCRIPT's (generalisation.py: its summary table, up to its first "Rerun:"
line). So no number in either is typed by hand. Scripts named on the command line are rerun
alone: their parts are replaced and the others kept as they are.
"""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
README = HERE.parent / "README.md"
PAGE = HERE.parent / "docs" / "benchmarks.md"
SCRIPTS = [
    ("One controller step, beside pink and placo (same robot, same constraints)", "peers.py"),
    ("A task QP without a skill, beside pink's solve_ik on its own problems", "task_qp.py"),
    ("Cost maps: 2500 contexts × 100 steps", "maps.py"),
    ("The whole command", "cli.py"),
    ("Learning", "learning.py"),
    ("Kinematics", "kinematics.py"),
    ("A detour around an obstacle that blocks the learned motion", "detour.py"),
    ("Obstacles across generated transports, the held object in the model", "obstacle_placements.py"),
    ("Sliding along an obstacle, beside the held step", "sliding.py"),
    ("Whole-horizon optimisation", "horizon.py"),
    ("The PCA rule on small and large robots", "pca_rule.py"),
    ("GMR output covariance: moment matching vs the paper's β²", "gmr_rules.py"),
    ("Task frames: task-parameterized skills beside the paper's model", "task_frames.py"),
    ("Hands held in orientation: the gripper's pose beside position only", "orientation.py"),
    ("Importing recorded demonstrations", "recordings.py"),
    ("The robot's limits in the compiled rollout", "limits.py"),
    ("The default controller: joint space beside latent space", "default_controller.py"),
    ("Every QP backend on the controller's own step problems, cold and warm", "qp_backends.py"),
    ("Obstacles and self-collision: the compiled step, and beside placo", "collisions.py"),
    ("Generalisation on generated scenes", "generalisation.py"),
]
#: The script whose output's head is README's one table.
README_SCRIPT = "generalisation.py"
BEGIN, END = "<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"


def replace_section(path: Path, body: str, begin: str = BEGIN, end: str = END) -> None:
    text = path.read_text()
    start, stop = text.index(begin), text.index(end) + len(end)
    path.write_text(text[:start] + body + text[stop:])


def head(output: str) -> str:
    """A script's output up to and including its first "Rerun:" line."""
    lines = output.splitlines()
    last = next(i for i, line in enumerate(lines) if line.startswith("Rerun:"))
    return "\n".join(lines[:last + 1])


def part(title: str, script: str, output: str) -> str:
    return "\n".join([f"## {title}", "", f"`python benchmarks/{script}`:", "", output, ""])


def kept_parts() -> dict:
    """script → its part of the page as it stands (for a partial rerun)."""
    text = PAGE.read_text()
    body = text[text.index(BEGIN) + len(BEGIN):text.index(END)]
    parts = {}
    for chunk in body.split("\n## ")[1:]:
        for title, script in SCRIPTS:
            if chunk.startswith(title + "\n"):
                parts[script] = "## " + chunk.rstrip("\n") + "\n"
    return parts


def run(script: str) -> str:
    print(f"running {script} ...", file=sys.stderr, flush=True)
    return subprocess.run([sys.executable, script], cwd=HERE, capture_output=True, text=True, check=True).stdout.strip()


def main(only=()):
    unknown = sorted(set(only) - {s for _, s in SCRIPTS})
    if unknown:
        raise SystemExit(f"unknown benchmark scripts {unknown}; they are {[s for _, s in SCRIPTS]}")
    kept = kept_parts() if only else {}
    outputs, parts = {}, [BEGIN, ""]
    for title, script in SCRIPTS:
        if only and script not in only and script in kept:
            parts.append(kept[script])
            continue
        outputs[script] = run(script)
        parts.append(part(title, script, outputs[script]))
    parts.append(END)
    replace_section(PAGE, "\n".join(parts))
    if README_SCRIPT in outputs:
        body = ["", f"`python benchmarks/{README_SCRIPT}`:", "", head(outputs[README_SCRIPT]), ""]
        replace_section(README, "\n".join([BEGIN, *body, END]))
    print(f"wrote the benchmark sections of {PAGE} and {README}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])

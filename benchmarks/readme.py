"""Run every benchmark script and write their output into the documentation's benchmark page and
README.md's one table.

Run: python benchmarks/readme.py   (several minutes; the bench extra gives the peers)
     python benchmarks/readme.py limits.py default_controller.py   (only these; the other sections stay)

docs/benchmarks.md and README.md hold a section between the lines ``<!-- benchmarks:begin -->``
and ``<!-- benchmarks:end -->``; this script replaces the page's with every script's own output
(its tables and the line saying how to rerun it), one ``## title`` part per script, and README's
with one table: the first table of README_TABLE's first script (generalisation.py, a row per robot)
with columns of the first tables of the others joined by robot (obstacle_placements.py: the
passable pairs done, the impassable said blocked), then the first script's lines after its table
up to its first "Rerun:", and the others' machine and "Rerun:" lines. So no number in either is
typed by hand. Scripts named on the command line are rerun alone: their parts are replaced and
the others kept as they are (README's table from the page's parts where a script of it was not
rerun).
"""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # _common, also when this file is loaded from elsewhere (tests/test_docs.py)
from _common import table  # noqa: E402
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
#: README's one table: the first script's first table, and columns of the others' first tables
#: (header → the header README gives it) joined by their first column (the robot).
README_TABLE = [("generalisation.py", {}),
                ("obstacle_placements.py", {"done": "obstacles: passable pairs done",
                                            "impassable said blocked": "obstacles: impassable said blocked"})]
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


def output_of(part_text: str) -> str:
    """A script's output as :func:`part` wrote it into the page."""
    return "\n".join(part_text.strip("\n").splitlines()[4:])


def first_table(output: str) -> tuple[list, list, list]:
    """(headers, rows of cells, the lines after the table up to the first "Rerun:" line inclusive)
    of a script's output whose first lines hold a markdown table."""
    lines = head(output).splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    stop = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))

    def cells(line):
        return [c.strip() for c in line.strip().strip("|").split("|")]

    return cells(lines[start]), [cells(line) for line in lines[start + 2:stop]], [line for line in lines[stop:] if line.strip()]


def joined_table(outputs: dict) -> str:
    """README's one table (:data:`README_TABLE`) from the scripts' outputs, and their footers."""
    headers, rows, notes = first_table(outputs[README_TABLE[0][0]])
    for script, columns in README_TABLE[1:]:
        theirs, their_rows, _ = first_table(outputs[script])
        their_notes = head(outputs[script]).splitlines()[-2:]  # its machine line and its Rerun line
        index = [theirs.index(h) for h in columns]
        by_key = {r[0]: r for r in their_rows}
        headers = headers + list(columns.values())
        rows = [r + [by_key[r[0]][i] if r[0] in by_key else "–" for i in index] for r in rows]
        notes = notes + their_notes
    scripts = " and ".join(f"`python benchmarks/{script}`" for script, _ in README_TABLE)
    return "\n".join([f"{scripts}:", "", table(headers, rows), "", *notes])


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
    if any(script in outputs for script, _ in README_TABLE):
        have = {script: outputs[script] if script in outputs else output_of(kept[script]) for script, _ in README_TABLE}
        replace_section(README, "\n".join([BEGIN, "", joined_table(have), "", END]))
    print(f"wrote the benchmark sections of {PAGE} and {README}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])

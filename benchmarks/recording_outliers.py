"""The importer's outlier flags and trimming on real recordings and on perturbations of them.

For every task folder of recordings given (ROS 1 bags of one robot): each recording read as it is
and rewritten unchanged (so that every set below is read the same way), imported as the task, its
flags counted (false flags, unless ``--aborted NAME`` names a known true outlier) and its trimming
measured: the hand's largest displacement over each cut part from the first / last sample kept
(mm), and where the kept demonstration ends against the recording's last sample (mm). Then, per
task, ``--draws`` sets in which one recording is made wrong (pbdqp.recordings.perturbations): cut
short at 40–70 % of its hand's path, its end moved 0.3–0.5 m (a random direction), time-stretched 2×,
or a recording of another task mixed in — each set imported, the perturbed recording flagged or
not (and which evidence named it), any other flagged (a false flag). With ``--synthetic N``, also N
clean synthetic task sets (pbdqp.recordings.synthetic), whose every flag is a false one.

Run: python benchmarks/recording_outliers.py --recordings DIR/kuka_lwr4 --urdf DIR/kuka_lwr4/lwr4plus.urdf \\
       --hand tool --topic /KUKA/joint_states [--draws 5] [--aborted demo_x_2016-08-10-11-34-55.bag]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from _common import machine, table

from pbdqp.kinematics.robot import Robot
from pbdqp.recordings import import_recordings
from pbdqp.recordings.importer import read_one
from pbdqp.recordings.perturbations import cut_short, end_moved, time_stretched, write_like

KINDS = ("cut short", "end moved", "time-stretched 2×", "another task")


def raw_recordings(folder: Path, robot, topic: str) -> list:
    """[(name, t, θ, onset, end)] of every bag in ``folder``: the cleaned times and joints, the
    motion's onset and end (seconds) as the importer's trimming finds them."""
    out = []
    for path in sorted(folder.glob("*.bag")):
        raw = read_one(path, robot, topic=topic, trim=False)
        cut = read_one(path, robot, topic=topic).trim
        out.append((path.name, raw.t, raw.theta, float(raw.t[cut.start]), float(raw.t[cut.stop])))
    return out


def import_set(recordings, robot, folder: Path) -> object:
    """Write (name, t, θ, ...) recordings into ``folder`` and import them (nothing written beside)."""
    folder.mkdir(parents=True, exist_ok=True)
    files = [write_like(folder / name, t, theta, robot) for name, t, theta, *_ in recordings]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return import_recordings("set", files, robot, topic="/joint_states", objects="end", write=False)


def trimming_rows(task: str, recordings, result) -> list:
    """Per recording: seconds and hand mm cut at each end, the kept end's distance from the last sample."""
    rows = []
    for (name, t, theta, *_), r in zip(recordings, result.recordings):
        rows.append((task, name, r.trim.still_start, r.trim.still_end, 1e3 * r.cut_travel[0], 1e3 * r.cut_travel[1],
                     "; ".join(result.flags.get(name, [])) or "-"))
    return rows


def near_miss(result, name: str) -> str:
    """How close a recording not flagged came: its end and path ratios and timing z-scores."""
    from pbdqp.recordings.importer import hand_paths
    from pbdqp.recordings.outliers import end_distances, path_distances, peak_speeds, robust_z

    recs = result.recordings
    k = [r.name for r in recs].index(name)
    paths = hand_paths(recs, 1)
    end, path = end_distances(paths[:, -1]), path_distances(paths)
    durations = np.array([r.t[-1] for r in recs])
    peak = peak_speeds(paths, durations)
    return (f"end {end[k] / np.median(end):.1f}×, path {path[k] / np.median(path):.2f}×, duration z "
            f"{robust_z(np.log(durations))[k]:.1f}, peak speed z {robust_z(np.log(peak))[k]:.1f}")


def synthetic_false_flags(sets: int, seed: int = 0) -> tuple:
    """Clean real-like task sets of the Panda (pbdqp.recordings.synthetic: one reach per set, 5–12
    recordings, starts and ends spread 0.02–0.15 rad per joint, durations 3–5.5 s, 500 Hz, noise),
    nothing made wrong: (false flags, recordings, sets with a flag, the flags)."""
    from pbdqp.recordings.synthetic import recording_samples
    from pbdqp.scenes import load

    robot = load("panda_cube").robot
    total = sets_with = 0
    said = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(sets):
            rng = np.random.default_rng(seed + k)
            n = int(rng.integers(5, 13))
            target = robot.clip(robot.rest + rng.uniform(-0.6, 0.6, robot.n_joints))
            start = robot.clip(robot.rest + rng.uniform(-0.3, 0.3, robot.n_joints))
            spread_start, spread_end = rng.uniform(0.02, 0.15), rng.uniform(0.02, 0.1)
            recs = []
            for j in range(n):
                a = robot.clip(start + rng.uniform(-spread_start, spread_start, robot.n_joints))
                b = robot.clip(target + rng.uniform(-spread_end, spread_end, robot.n_joints))
                t, theta, *_ = recording_samples(rng, a, b, duration=rng.uniform(3.0, 5.5),
                                                 still=(rng.uniform(0.2, 1.5), rng.uniform(0.0, 1.5)))
                order = np.argsort(t, kind="stable")
                recs.append((f"set{k}_{j}.bag", t[order], theta[order]))
            result = import_set(recs, robot, Path(tmp) / f"set{k}")
            total += n
            sets_with += bool(result.flags)
            said += [f"set {k} ({n} recordings) {name}: {'; '.join(v)}" for name, v in result.flags.items()]
    return len(said), total, sets_with, said


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--recordings", required=True, type=Path, help="a folder of task folders of .bag recordings")
    parser.add_argument("--urdf", required=True, type=Path)
    parser.add_argument("--hand", required=True)
    parser.add_argument("--topic", required=True)
    parser.add_argument("--draws", type=int, default=5, help="perturbed sets per task and kind")
    parser.add_argument("--aborted", action="append", default=[], help="a recording known to be a true outlier")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--synthetic", type=int, default=0, help="also this many clean synthetic sets: their false flags")
    args = parser.parse_args(argv)
    robot = Robot.from_urdf(args.urdf, hands=[args.hand])
    tasks = {p.name: raw_recordings(p, robot, args.topic) for p in sorted(args.recordings.iterdir()) if any(p.glob("*.bag"))}
    rng = np.random.default_rng(args.seed)
    trims, summary, misses = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for task, recs in tasks.items():
            base = import_set(recs, robot, tmp / task / "base")
            false = sorted(set(base.flags) - set(args.aborted))
            trims += trimming_rows(task, recs, base)
            summary.append((task, "none", len(recs), "-", f"{len(false)} ({', '.join(false) or '-'})"))
            usable = [k for k, r in enumerate(recs) if r[0] not in args.aborted]
            others = [r for name, rs in tasks.items() if name != task for r in rs if r[0] not in args.aborted]
            for kind in KINDS:
                caught, false_flags, evidence = 0, 0, set()
                for d in range(args.draws):
                    k = int(rng.choice(usable))
                    name, t, theta, onset, end = recs[k]
                    changed = list(recs)
                    if kind == "cut short":
                        changed[k] = (name, *cut_short(robot, t, theta, onset, end, rng.uniform(0.4, 0.7)))
                    elif kind == "end moved":
                        direction = rng.normal(size=3)
                        shift = rng.uniform(0.3, 0.5) * direction / np.linalg.norm(direction)
                        changed[k] = (name, *end_moved(robot, t, theta, onset, end, shift)[:2])
                    elif kind == "time-stretched 2×":
                        changed[k] = (name, *time_stretched(t, theta, 2.0))
                    else:
                        other = others[int(rng.integers(len(others)))]
                        name = "zz_other_" + other[0]
                        changed.append((name, *other[1:]))
                    result = import_set(changed, robot, tmp / task / f"{kind}{d}")
                    flagged = name in result.flags
                    caught += flagged
                    if flagged:
                        evidence |= {reason.split(":")[0] for reason in result.flags[name]}
                    else:
                        misses.append((task, kind, d, name, near_miss(result, name)))
                    false_flags += len(set(result.flags) - {name} - set(args.aborted))
                summary.append((task, kind, args.draws, f"{caught} of {args.draws}", str(false_flags)))
    print("Outlier flags on real recordings and their perturbations (one recording made wrong per set):\n")
    print(table(("task", "perturbation", "sets", "perturbed flagged", "false flags"), summary))
    print("\nTrimming of every recording as it is (hand mm: the largest displacement over the cut part from "
          "the kept sample next to it):\n")
    print(table(("task", "file", "cut start [s]", "cut end [s]", "cut start [mm]", "cut end [mm]", "flag"),
                [(a, b, f"{c:.2f}", f"{d:.2f}", f"{e:.2f}", f"{f:.2f}", g) for a, b, c, d, e, f, g in trims]))
    if misses:
        print("\nmissed: " + "; ".join(f"{t} {k} #{d} ({n}: {why})" for t, k, d, n, why in misses))
    if args.synthetic:
        false, total, sets_with, said = synthetic_false_flags(args.synthetic, args.seed)
        print(f"\nClean synthetic sets (nothing made wrong): {false} false flags of {total} recordings, in {sets_with} of "
              f"{args.synthetic} sets:")
        print("\n".join(f"- {line}" for line in said) or "- none")
    print("\n" + machine())
    print("Rerun: python benchmarks/recording_outliers.py " + " ".join(sys.argv[1:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())

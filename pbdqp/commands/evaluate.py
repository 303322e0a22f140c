"""``pbdqp evaluate``: leave-one-out (or K-fold) cross-validation of a task's demonstrations, printed and written."""

from __future__ import annotations

import json
import time
import warnings

from ..util.files import save_figure, write_text
from .common import CLIError, load_task, out_dir, robot_of, say_kernel, view_of

#: The columns of ``pbdqp evaluate``'s table and what each holds
EVALUATE_COLUMNS = {
    "held out": "the demonstration left out of the learning and reproduced from its own start and object",
    "fold": "the fold it was held out in",
    "end err [mm]": "the hands' last positions against the held-out demonstration's own, mm",
    "grasp err [mm]": "where the hand is when its command closes against where the demonstration's was, mm (-: no grasp)",
    "path dist [mm]": "the mean distance of the hand's path to the closest point of the demonstration's path, mm",
    "fastest / URDF": "the fastest joint speed over its URDF limit (1.00: at the limit, which the controller holds; the "
                      "step is cut to it)",
    "reached": "every moment the demonstrations agree on met, judged by the reproduction itself (as in pbdqp run)",
    "outside": "how far the held-out context lies beyond the others' range, in multiples of their spread (-: inside)",
}


def cmd_evaluate(args):
    from ..evaluation import evaluate
    from ..scenes.report import format_table, legend, outside_cell
    from ..viz import figures

    t_start = time.perf_counter()
    task = load_task(args.task, args.tasks)
    robot = robot_of(task, args)
    task.demos.check_robot(robot)
    folds = "loo" if args.folds == "loo" else _fold_count(args.folds)
    out = out_dir(args.out, args.task, args.force)
    say_kernel()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=UserWarning)  # held-out starts and contexts outside: the table's column
        result = evaluate(task.demos, robot, folds=folds)
    rows = [(f.demonstration, f.fold, round(1e3 * f.end_error, 2), "-" if f.grasp_error is None else round(1e3 * f.grasp_error, 2),
             round(1e3 * f.path_distance, 1), round(f.fastest, 2), "-" if f.reached is None else ("yes" if f.reached else "no"),
             outside_cell(f.extrapolation)) for f in result.folds]
    print(f"Cross-validation of {args.task} ({'leave one out' if folds == 'loo' else f'{folds} folds'}, "
          f"{len(result.folds)} demonstrations, joint space with the robot's limits):")
    print(format_table(rows, tuple(EVALUATE_COLUMNS)))
    summary = result.summary()
    line = f"\nend error median {1e3 * summary['end_error']['median']:.2f} mm, max {1e3 * summary['end_error']['max']:.2f} mm"
    if summary["grasp_error"]:
        line += f"; grasp error median {1e3 * summary['grasp_error']['median']:.2f} mm, max {1e3 * summary['grasp_error']['max']:.2f} mm"
    print(line + f"; path distance median {1e3 * summary['path_distance']['median']:.1f} mm (the demonstrations lie "
                 f"{1e3 * summary['demonstration_distance']:.1f} mm from each other); reached {summary['reached']} of {summary['folds']}")
    print("columns:\n" + legend(EVALUATE_COLUMNS, EVALUATE_COLUMNS))
    write_text(out / "evaluation.json", json.dumps({"task": args.task, "folds_rule": args.folds, **result.to_dict()}, indent=2))
    fig = figures.held_out_paths(result, view=view_of(robot))
    save_figure(fig, out / "held_out_paths.png")
    figures.plt.close(fig)
    print(f"\nwrote {out / 'evaluation.json'} and {out / 'held_out_paths.png'} in {time.perf_counter() - t_start:.1f} s")


def _fold_count(text: str) -> int:
    """The K of --folds K (an integer ≥ 2), or a CLIError."""
    try:
        k = int(text)
    except ValueError:
        raise CLIError(f"--folds must be 'loo' or an integer ≥ 2, got {text!r}") from None
    if k < 2:
        raise CLIError(f"--folds must be 'loo' or an integer ≥ 2, got {k}")
    return k

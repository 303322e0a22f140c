"""``pbdqp solvers``: every QP backend on the controller's step problems (pbdqp.benchmarking), printed and written."""

from __future__ import annotations

import time
from pathlib import Path

from ..util.files import write_text
from .common import CLIError, load_task, robot_of, say_kernel


def cmd_solvers(args):
    from ..benchmarking import check_solvers, compare_solvers, read_problems, uninstalled_backends, write_problems
    from ..benchmarking import report as solvers_report
    from ..benchmarking.qp_backends import HORIZON
    from ..benchmarking.settings import check_settings
    from ..benchmarking.task_problems import task_problem_sets
    from ..scenes import available

    t_start = time.perf_counter()
    if args.solvers is not None and not [s for s in args.solvers.split(",") if s]:
        raise CLIError(f"--solvers {args.solvers!r} names no solver (give them as A,B,...)")
    solvers = check_solvers(None if args.solvers is None else [s for s in args.solvers.split(",") if s])
    if "analytic" in solvers and args.problems is None:
        raise CLIError("--solvers: analytic (the closed form −P⁻¹q) takes no constraint, and every step problem "
                       "holds the robot's limits as rows; leave it out")
    if not args.away >= 0:
        raise CLIError(f"--away must be ≥ 0 radians, got {args.away}")
    if not args.time_limit > 0:
        raise CLIError(f"--time-limit must be > 0 seconds, got {args.time_limit}")
    out = Path(args.out) / "solvers"
    if args.problems is not None:
        if args.task:
            raise CLIError("give tasks or --problems DIR, not both")
        try:
            sets = read_problems(args.problems)
        except ValueError as exc:
            raise CLIError(str(exc)) from None
        what = f"{sum(map(len, sets.values()))} problems of {args.problems} (reference: daqp's solution)"
    else:
        if args.task:
            tasks = {name: load_task(name, args.tasks) for name in args.task}
        else:  # every taught task, each read once
            tasks = {name: task for name in available(args.tasks)
                     if (task := load_task(name, args.tasks, taught=False)).demos is not None}
        sets, what = task_problem_sets(tasks, lambda task: robot_of(task, args), away=args.away, space=args.space)
        say_kernel()
    try:
        chosen = check_settings(None if args.settings is None else [s for s in args.settings.split(",") if s])
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    result = compare_solvers(sets, solvers, settings=chosen, time_limit=args.time_limit)
    head = (f"{what}; solved = found and within {result.tolerance:g} rad of the reference; time limit {args.time_limit:g} s "
            "per problem")
    missing = uninstalled_backends()
    if missing and args.solvers is None:
        head += f"; not installed here, so not compared (qpsolvers knows them): {', '.join(missing)}"
    print(head + ":")
    horizons = any(k.endswith(HORIZON) for k in sets)
    for title, text in solvers_report.tables(result, horizons):
        print(f"\n{title}\n\n{text}")
    print("\ncolumns:\n" + solvers_report.legend(result.headers(chosen[0])))
    for name in chosen:
        print(f"\nwhich to pick (settings {name}; the fastest that solved every problem, cold and warm):\n"
              + solvers_report.picks_text(result, name))
        print(f"\nnot solved, by status (settings {name}):\n" + solvers_report.failures_text(result, name))
    try:
        out.mkdir(parents=True, exist_ok=True)
        result.write_csv(out / "results.csv")
        files = write_problems(sets, out)
        figure = result.plot(out / "latency.png")
        write_text(out / "report.md", solvers_report.markdown(head, result, horizons, files, figure))
    except OSError as exc:
        raise CLIError(f"cannot write to output folder {out}: {exc.strerror or exc}") from None
    print(f"\nwrote {out / 'results.csv'} ({len(result.results)} rows), {out / 'report.md'}, {out / 'latency.png'}, "
          f"{len(files)} problems in {out / 'problems'} and {out / 'pbdqp_steps.py'} (python pbdqp_steps.py run --author NAME: qpbenchmark on them) "
          f"in {time.perf_counter() - t_start:.1f} s")

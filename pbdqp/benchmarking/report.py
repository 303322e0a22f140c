"""What ``pbdqp solvers`` prints and writes to report.md: the tables, a legend of every column, the
failures of every backend by status, and which backend to pick for each problem family — all
computed from the run's own results (:class:`~pbdqp.benchmarking.qp_backends.Comparison`)."""

from __future__ import annotations

import os
import platform

import numpy as np

from ..scenes.report import format_table, markdown_table
from .qp_backends import DEADLINE, RESIDUAL_SHIFT, RUNTIME_SHIFT, percent

#: What every column of the comparison's tables means (:data:`~pbdqp.benchmarking.qp_backends.HEADERS`)
COLUMNS = {
    "solver": "the QP backend (qpsolvers' name; active_set: pbdqp's compiled dual active set, the controller's own)",
    "solved": "the share of the problems (cold) where the backend found a step within the tolerance (max-abs, rad) of "
              "the reference step; a share below 100 % never reads 100 %",
    "valid": "the share found with the primal residual, the dual residual and the duality gap below qpbenchmark's "
             "tolerances of the settings",
    "runtime sgm [ms]": f"the cold solve times' shifted geometric mean (shift {RUNTIME_SHIFT:g} s, qpbenchmark's), a "
                        "problem not answered counted at its time limit",
    "cold p50 [ms]": "the median solve time with a fresh solver per problem (problems found)",
    "cold p90 [ms]": "the 90th percentile of those times",
    "cold max [ms]": "the largest of those times",
    "warm p50 [ms]": "the median solve time with one solver over a set's problems in order, as a controller calls it "
                     "(proxsuite warm-starts its QP object; the others start each call afresh)",
    "warm p90 [ms]": "the 90th percentile of those times",
    "warm/cold p50": "the warm median over the cold median (below 1: warm is faster)",
    "warm/cold max": "the warm maximum over the cold maximum",
    "over 1 ms": f"the problems past a {1e3 * DEADLINE:g} ms control-loop deadline, cold / warm (a problem not solved "
                 "counts as past it)",
    "largest error [rad]": "the largest max-abs distance of a found step from the reference step",
    "vs analytic [rad]": "the largest max-abs distance of a found step from the closed form −P⁻¹q, over the problems "
                         "where no constraint is active at the reference (nan: no such problem)",
    "primal residual sgm": f"the shifted geometric mean (shift {RESIDUAL_SHIFT:g}) of qpsolvers' primal residual of "
                           "the cold solutions, on the problem as written to problems/ (nan: the backend gives none)",
    "dual residual sgm": "the same of the dual residual",
    "duality gap sgm": "the same of the duality gap",
}


def legend(headers) -> str:
    """One line per column of ``headers``: what it holds and its unit."""
    return "\n".join(f"- {h}: {COLUMNS[h]}" for h in headers)


def _ms(seconds: float) -> str:
    """Seconds as milliseconds with three significant digits, no exponent."""
    v = 1e3 * seconds
    return f"{v:.0f}" if v >= 100 else f"{v:.3g}"


def picks_text(comparison, settings: str = "default") -> str:
    """Which backend to pick for each problem family, from :meth:`Comparison.picks`: the fastest that
    solved every problem of the family (cold and warm) and the runner-up, with their runtimes; where
    none solved every one, the one that solved most."""
    lines = []
    for pick in comparison.picks(settings):
        ranked, n = pick["ranked"], pick["problems"]
        every = [r for r in ranked if r[1] == 1.0]
        head = f"- {pick['family']} ({n} problem{'' if n == 1 else 's'}): "
        if every:
            best = every[0]
            text = head + f"{best[0]}, the fastest that solved every one (runtime sgm {_ms(best[2])} ms)"
            if len(every) > 1:
                second = every[1]
                text += f"; runner-up {second[0]} ({_ms(second[2])} ms, {second[2] / best[2]:.2g}× as long)"
            elif len(ranked) > 1:
                second = ranked[1]
                text += f"; no other solved every one (next: {second[0]}, {percent(second[1])} solved)"
        elif ranked:
            best = ranked[0]
            text = head + f"no backend solved every one; most solved: {best[0]} ({percent(best[1])}, runtime sgm {_ms(best[2])} ms)"
        else:
            text = head + "no backend ran"
        lines.append(text)
    return "\n".join(lines)


def failures_text(comparison, settings: str = "default") -> str:
    """Per backend, its problems not solved (cold and warm counted apart) by status."""
    lines = []
    total = {name: sum(r["solver"] == name and r["settings"] == settings for r in comparison.results) for name in comparison.solvers}
    for name, statuses in comparison.failures(settings).items():
        if not statuses:
            lines.append(f"- {name}: none of {total[name]}")
            continue
        parts = ", ".join(f"{k} ×{v}" for k, v in sorted(statuses.items(), key=lambda kv: -kv[1]))
        lines.append(f"- {name}: {sum(statuses.values())} of {total[name]} — {parts}")
    return "\n".join(lines)


def tables(comparison, horizons: bool, form=format_table) -> list[tuple[str, str]]:
    """(title, table) per settings, the whole-horizon QPs apart when there are some; ``form`` writes
    one (:func:`~pbdqp.scenes.report.format_table`, plain text, or ``markdown_table``)."""
    out = []
    for name in comparison.settings:
        out.append((f"settings: {name}", form(comparison.rows(name), comparison.headers(name))))
        if horizons:
            out.append((f"settings: {name}, whole-horizon QPs", form(comparison.rows(name, horizon=True), comparison.headers(name))))
    return out


def markdown(head: str, comparison, horizons: bool, files, figure) -> str:
    """report.md of ``pbdqp solvers``: what was run, the machine and versions, the tolerance, the
    tables, the legend, the failures by status and which backend to pick."""
    import qpsolvers

    from .. import __version__

    lines = ["# pbdqp solvers", "", head, "", f"- machine: {platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} cores, {platform.system()} {platform.release()}; Python {platform.python_version()}",
             f"- versions: pbdqp {__version__}, qpsolvers {qpsolvers.__version__}, numpy {np.__version__}",
             f"- solved: the backend found a step within {comparison.tolerance:g} rad (max-abs) of the reference; settings: "
             "pbdqp's defaults (pbdqp.qp.DEFAULT_SETTINGS), the cost scaled by its largest diagonal entry",
             f"- problems: {len(files)} files in problems/ (qpsolvers Problem.save), named as in results.csv's `problem` column; "
             "`python pbdqp_steps.py run --author NAME` runs them with qpbenchmark itself (results/qpbenchmark.csv, "
             "which joins results.csv on problem, solver and settings)", ""]
    for title, text in tables(comparison, horizons, markdown_table):
        lines += [f"## {title}", "", text, ""]
    lines += ["## Columns", "", legend(comparison.headers(comparison.settings[0])), ""]
    for name in comparison.settings:
        lines += [f"## Which to pick (settings {name}, from this run)", "",
                  "Per problem family, the fastest backend (cold runtime sgm) that solved every problem, cold and warm:", "",
                  picks_text(comparison, name), "",
                  f"## Not solved, by status (settings {name})", "", failures_text(comparison, name), ""]
    lines += [f"![per-problem latency]({figure.name})", ""]
    return "\n".join(lines)

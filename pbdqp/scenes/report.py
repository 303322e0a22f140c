"""What `pbdqp run` reports: Table II, per-position outcomes, learned-constraint ratios, report.md."""

from __future__ import annotations

import numpy as np

from .evaluate import closed_interval


def constraint_ratios(skill, robot, active_hands) -> dict:
    """How strongly the learned covariances constrain the task (DESIGN.md §4, paper Fig. 4).

    - ``hand_object_at_grasp``: the smallest trace of the hand–object covariance Σ̂^y of the active
      hands over the 10 steps from the grasp (the hand closing), divided by its time average
      (small: a relative constraint at the grasp);
    - ``hand_at_end``: trace of the hand-path covariance Σ̂^x of the active hands at the last step,
      divided by its time average (small: an absolute constraint at the goal).
    """
    idx = np.concatenate([np.arange(3 * k, 3 * k + 3) for k in active_hands])
    grasp = [closed_interval(skill.hands()[:, k]) for k in active_hands]
    steps = [g[0] for g in grasp if g is not None]
    out = {}
    cy = np.trace(skill.reference("y").cov[:, idx][:, :, idx], axis1=1, axis2=2)
    cx = np.trace(skill.reference("x").cov[:, idx][:, :, idx], axis1=1, axis2=2)
    if steps:
        out["hand_object_at_grasp"] = float(cy[steps[0]: steps[0] + 10].min() / cy.mean())
        out["grasp_step"] = int(steps[0])
    out["hand_at_end"] = float(cx[-1] / cx.mean())
    return out


def format_table(rows, headers) -> str:
    """A plain-text table."""
    cells = [[str(h) for h in headers]] + [[f"{v:.4g}" if isinstance(v, float) else str(v) for v in r] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(headers))]
    lines = ["  ".join(c[i].rjust(widths[i]) for i in range(len(headers))) for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_table(rows, headers) -> str:
    """A Markdown table (cells as :func:`format_table` writes them)."""
    cells = [[f"{v:.4g}" if isinstance(v, float) else str(v) for v in r] for r in rows]
    lines = ["| " + " | ".join(map(str, headers)) + " |", "|" + "---|" * len(headers)]
    return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in cells])


def table2_rows(skill):
    return [(name, n, T, d, D, K) for name, n, T, d, D, K in skill.table()]


TABLE2_HEADERS = ("variable", "n", "T", "d-1", "D-1", "K")
RESULT_HEADERS = ("object x", "y", "z", "mean H", "grasp err [mm]", "goal err [mm]", "limits ok", "reached", "delay [s]", "outside",
                  "arm")


#: what every column of the reproductions' table means (printed under it and in report.md)
LEGEND = ("legend: mean H, eq. 12 averaged over the steps; grasp err, the hand's distance from its grasp point when "
          "its command closes; goal err, the object's (a reach: the hand's) final distance from the goal; limits ok, "
          "every posture within the URDF's position limits and every step within its velocity limits; reached, every "
          "moment the demonstrations agree on met (yes (detour): by a detour planned around an obstacle that blocked the "
          "learned motion; no (KIND): the moment missed, listed below); delay, the seconds the "
          "skill's phase waited for the arm beyond the skill's duration (no (unfinished): it gave up; no (blocked): an "
          "obstacle held the arm at its margin, named below); outside, how far the "
          "context lies outside the demonstrated ones, in multiples of their spread; arm, the arm chosen (paired "
          "tasks); clearance, the least distance kept from the scene's obstacles (URDF meshes)")


def result_headers(results) -> tuple:
    """The headers of :func:`result_rows`: RESULT_HEADERS, with the object's yaw and each task
    frame's position after z when the results have them."""
    names = sorted({n for r in results for n in r.get("frames", {})})
    extra = (("yaw [rad]",) if any("object_yaw" in r for r in results) else ()) + \
        tuple(f"{n} {c}" for n in names for c in ("x", "y", "z"))
    turn = ("grasp turn [deg]",) if any("grasp_angle" in r for r in results) else ()
    clearance = ("clearance [mm]",) if any("clearance" in r for r in results) else ()
    return RESULT_HEADERS[:3] + extra + RESULT_HEADERS[3:5] + turn + RESULT_HEADERS[5:] + clearance


def result_rows(results):
    """One row per result, in the columns of :func:`result_headers`."""
    names = sorted({n for r in results for n in r.get("frames", {})})
    with_yaw = any("object_yaw" in r for r in results)
    with_turn = any("grasp_angle" in r for r in results)
    with_clearance = any("clearance" in r for r in results)
    rows = []
    for r in results:
        p = r["object_position"][:3]
        g = [v for v in r["grasp_distance"].values() if v is not None]
        extra = ((round(r.get("object_yaw", 0.0), 3),) if with_yaw else ()) + \
            tuple(round(r["frames"][n]["position"][c], 4) if n in r.get("frames", {}) else "-" for n in names for c in range(3))
        turn = (("-" if not r.get("grasp_angle") else round(max(r["grasp_angle"].values()), 2)),) if with_turn else ()
        rows.append((round(p[0], 4), round(p[1], 4), round(p[2], 4)) + extra + (r["H_mean"],
                     "-" if not g else round(1000 * max(g), 1)) + turn + (round(1000 * max(r["goal_distance"].values()), 1),
                     "yes" if r["limits_respected"] else "no", reached_cell(r), round(r.get("delay", 0.0), 2), outside_cell(r),
                     r.get("selected_arm", "-")) +
                    ((round(1000 * r["clearance"], 1) if "clearance" in r else "-",) if with_clearance else ()))
    return rows


def reached_cell(r) -> str:
    """"yes" ("yes (detour)" when met by a planned detour, :mod:`pbdqp.planning`), or "no (KIND)"
    of a result's own judgement (:mod:`pbdqp.control.outcome`): "no (blocked)" when an obstacle held the arm (:mod:`pbdqp.control.blocking`), "no (unfinished)"
    when the phase gave up, else the kind of moment missed that matters most (a grasp, else a
    release, the end, a via-point), "no (diverged)" when flagged, "-" when not judged."""
    if r.get("reached") is None:
        return "-"
    if r["reached"]:
        return "yes (detour)" if (r.get("detour") or {}).get("planned") else "yes"
    if r.get("blocked"):
        return "no (blocked)"
    if not r.get("finished", True):
        return "no (unfinished)"
    kinds = [m["kind"] for m in r.get("moments", []) if not m["met"]]
    first = next((k for k in ("grasp", "release", "end", "via-point") if k in kinds), None)
    return f"no ({first})" if first else ("no (diverged)" if r.get("diverged") else "no")


def outside_cell(r) -> str:
    """How far the context lies outside the demonstrated ones, in multiples of their spread ("-": inside)."""
    extrapolation = r.get("extrapolation")
    if not extrapolation:
        return "-"
    return f"{max(e['times'] for e in extrapolation.values()):.1f}×"


def markdown(task_name: str, skill, results, ratios, figures) -> str:
    """report.md: the task's Table II, per-position results and the figures."""
    lines = [f"# pbdqp run {task_name}", "", "## Table II (automatic model selection)", "",
             "| variable | n | T | d−1 | D−1 | K |", "|---|---|---|---|---|---|"]
    lines += [f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]} | {r[5]} |" for r in table2_rows(skill)]
    lines += ["", "## Learned constraints", ""]
    lines += [f"- {k}: {v:.3g}" for k, v in ratios.items()]
    lines += ["", "## Reproductions", "", "| object (x, y, z) [m] | mean H | grasp error [mm] | goal error [mm] | grasp ok | goal ok | "
              "limits ok | reached | delay [s] | outside the demonstrations | arm |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        g = [v for v in r["grasp_distance"].values() if v is not None]
        lines.append(f"| {tuple(round(v, 4) for v in r['object_position'][:3])} | {r['H_mean']:.4g} | "
                     f"{'-' if not g else f'{1000 * max(g):.1f}'} | {1000 * max(r['goal_distance'].values()):.1f} | "
                     f"{'yes' if r['grasp_reached'] else 'no'} | {'yes' if r['goal_reached'] else 'no'} | "
                     f"{'yes' if r['limits_respected'] else 'no'} | {reached_cell(r)} | {r.get('delay', 0.0):.2f} | {outside_cell(r)} | "
                     f"{r.get('selected_arm', '-')} |")
    lines += ["", LEGEND.replace("legend: ", "Legend: ", 1)]
    missed = [(r, r["missed"]) for r in results if r.get("missed")]
    if missed:
        lines += ["", "## Not reached", ""] + [f"- {tuple(round(v, 4) for v in r['object_position'][:3])}: {why}" for r, why in missed]
    flagged = [(r, r["diverged"]) for r in results if r.get("diverged")]
    if flagged:
        lines += ["", "## Flagged", ""] + [f"- {tuple(round(v, 4) for v in r['object_position'][:3])}: {why}" for r, why in flagged]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"

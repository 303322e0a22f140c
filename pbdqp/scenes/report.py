"""What `pbdqp run` reports: Table II, per-position outcomes, learned-constraint ratios, report.md."""

from __future__ import annotations

import numpy as np

from .evaluate import closed_interval


def constraint_ratios(skill, robot, active_hands) -> dict:
    """How strongly the learned covariances constrain the task (paper Fig. 4): ratios, no unit.

    - ``hand_object_at_grasp``: the smallest trace of the hand–object covariance Σ̂^y of the active
      hands over the 10 steps from the grasp (the hand closing), divided by its time average
      (small: a relative constraint at the grasp);
    - ``grasp_step``: the step (0-based, of T) where the first active hand's command closes;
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


def constraint_lines(ratios: dict, skill) -> list[str]:
    """The learned constraints of :func:`constraint_ratios` in words, each with its number."""
    out = []
    if "hand_object_at_grasp" in ratios:
        k = ratios["grasp_step"]
        out.append(f"- at the grasp (step {k} of {skill.T}, t = {skill.t[k]:.2f} s): the hand–object spread Σ̂^y is "
                   f"{ratios['hand_object_at_grasp']:.3g} of its average over the skill (hand_object_at_grasp; well below 1: "
                   "the hand is held relative to the object there)")
    out.append(f"- at the end: the hand-path spread Σ̂^x is {ratios['hand_at_end']:.3g} of its average over the skill "
               "(hand_at_end; well below 1: the hand is held at an absolute place there, the goal)")
    return out


def cell(value) -> str:
    """A table cell: a float with four significant digits, anything else as it prints."""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def format_table(rows, headers) -> str:
    """A plain-text table."""
    cells = [[str(h) for h in headers]] + [[cell(v) for v in r] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(headers))]
    lines = ["  ".join(c[i].rjust(widths[i]) for i in range(len(headers))) for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_table(rows, headers) -> str:
    """A Markdown table (cells as :func:`format_table` writes them)."""
    cells = [[cell(v) for v in r] for r in rows]
    lines = ["| " + " | ".join(map(str, headers)) + " |", "|" + "---|" * len(headers)]
    return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in cells])


def table2_rows(skill):
    return [(name, n, T, d, D, K) for name, n, T, d, D, K in skill.table()]


TABLE2_HEADERS = ("variable", "n", "T", "d-1", "D-1", "K")
#: Table II's columns (the paper's Table II)
TABLE2_COLUMNS = {
    "variable": "theta, the joint angles; x, the hands' positions; y, the hands' positions relative to the object "
                "(per task frame, a task-parameterized skill); h, the hands' open/close commands",
    "n": "the demonstrations learned from",
    "T": "the time steps of each, after the temporal alignment (DTW)",
    "d-1": "the variable's dimension in the data (time not counted)",
    "D-1": "its dimension in the latent space the PCA keeps",
    "K": "the Gaussians of its GMM, chosen by BIC (0: the variable is the same in every demonstration at every step, "
         "used as it is, no GMM)",
}
RESULT_HEADERS = ("object x [m]", "y [m]", "z [m]", "mean H", "grasp err [mm]", "goal err [mm]", "limits ok", "reached",
                  "delay [s]", "outside")


def columns(skill) -> dict:
    """What each column of the reproductions' tables holds and its unit, for ``skill`` (mean H's
    reference value is its latent dimension)."""
    D = sum(m.n_latent for m in skill.models.values())
    return {
        "object x [m]": "the object's position (x, y, z) in the robot's base frame, metres",
        "yaw [rad]": "the object's turn about the vertical from its demonstrated yaw, radians",
        "frame": "a task frame's position (x, y, z), metres",
        "mean H": f"eq. 12 averaged over the steps: the squared Mahalanobis distance of θ, x and y from the learned "
                  f"trajectories (no unit); a trajectory drawn like the demonstrations scores about their latent "
                  f"dimension, here {D} (the D-1 of θ, x and y); well below: as close as their mean; far above: unlike "
                  "what was shown",
        "grasp err [mm]": "the active hands' largest distance from their grasp points at the step their command closes, "
                          "mm (-: no hand closes, a reach)",
        "grasp turn [deg]": "the hand's turn away from the grasp's orientation at that step, degrees",
        "goal err [mm]": "the object's final distance from the goal (a reach: the hand's), mm",
        "grasp ok": "the grasp error within the scene's tolerance, its [goal] tolerance (-: no hand closes)",
        "goal ok": "the goal error within the scene's tolerance",
        "limits ok": "every posture within the URDF's position limits and every step within its velocity limits",
        "reached": "every moment the demonstrations agree on met, judged by the reproduction itself — yes; yes (detour): by "
                   "a detour planned around an obstacle that blocked the learned motion; no (grasp / release / end / "
                   "via-point): that moment missed, listed below the table; no (unfinished): the skill's phase ended before "
                   "its end; no (blocked): an obstacle held the arm at its margin; no (diverged): flagged, listed below",
        "delay [s]": "the seconds the skill's phase waited for the arm beyond the skill's duration (0: on the clock)",
        "outside": "how far the context lies beyond the demonstrated range, in multiples of its spread (0.6×: 0.6 spreads "
                   "past its edge; -: inside)",
        "arm": "the arm chosen of a paired task: the one whose reproduction has the lower mean H",
        "clearance [mm]": "the least distance kept from the scene's obstacles (URDF meshes), mm",
    }


def legend(headers, meanings: dict) -> str:
    """One line per column of ``headers`` (a task frame's "NAME x/y/z" once as "NAME x, y, z")."""
    lines, seen = [], set()
    for h in headers:
        if h in ("y [m]", "z [m]"):
            continue
        if h in meanings:
            lines.append(f"- {h}: {meanings[h]}")
            continue
        name = h.rsplit(" ", 1)[0]  # a task frame's coordinate
        if name not in seen:
            seen.add(name)
            lines.append(f"- {name} x, y, z: {meanings['frame']}")
    return "\n".join(lines)


def result_headers(results) -> tuple:
    """The headers of :func:`result_rows`: RESULT_HEADERS, with the object's yaw and each task
    frame's position after z, the grasp's turn, the arm (paired tasks) and the clearance when the
    results have them."""
    names = sorted({n for r in results for n in r.get("frames", {})})
    extra = (("yaw [rad]",) if any("object_yaw" in r for r in results) else ()) + \
        tuple(f"{n} {c}" for n in names for c in ("x", "y", "z"))
    turn = ("grasp turn [deg]",) if any("grasp_angle" in r for r in results) else ()
    arm = ("arm",) if any("selected_arm" in r for r in results) else ()
    clearance = ("clearance [mm]",) if any("clearance" in r for r in results) else ()
    return RESULT_HEADERS[:3] + extra + RESULT_HEADERS[3:5] + turn + RESULT_HEADERS[5:] + arm + clearance


def result_rows(results):
    """One row per result, in the columns of :func:`result_headers`."""
    names = sorted({n for r in results for n in r.get("frames", {})})
    with_yaw = any("object_yaw" in r for r in results)
    with_turn = any("grasp_angle" in r for r in results)
    with_clearance = any("clearance" in r for r in results)
    with_arm = any("selected_arm" in r for r in results)
    rows = []
    for r in results:
        p = r["object_position"][:3]
        g = [v for v in r["grasp_distance"].values() if v is not None]
        extra = ((round(r.get("object_yaw", 0.0), 3),) if with_yaw else ()) + \
            tuple(round(r["frames"][n]["position"][c], 4) if n in r.get("frames", {}) else "-" for n in names for c in range(3))
        turn = (("-" if not r.get("grasp_angle") else round(max(r["grasp_angle"].values()), 2)),) if with_turn else ()
        rows.append((round(p[0], 4), round(p[1], 4), round(p[2], 4)) + extra + (r["H_mean"],
                     "-" if not g else round(1000 * max(g), 1)) + turn + (round(1000 * max(r["goal_distance"].values()), 1),
                     "yes" if r["limits_respected"] else "no", reached_cell(r), round(r.get("delay", 0.0), 2),
                     outside_cell(r.get("extrapolation"))) +
                    ((r.get("selected_arm", "-"),) if with_arm else ()) +
                    ((round(1000 * r["clearance"], 1) if "clearance" in r else "-",) if with_clearance else ()))
    return rows


def reached_cell(r) -> str:
    """"yes" ("yes (detour)" when met by a planned detour, :mod:`pbdqp.planning`), or "no (KIND)"
    of a result's own judgement (:mod:`pbdqp.control.outcome`): "no (blocked)" when an obstacle held the arm
    (:mod:`pbdqp.control.blocking`), "no (unfinished)"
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


def outside_cell(extrapolation) -> str:
    """How far a context lies outside the demonstrated ones, in multiples of their spread, from a
    reproduction's ``extrapolation`` ("-": inside)."""
    if not extrapolation:
        return "-"
    times = max(e["times"] for e in extrapolation.values())
    return f"{times:.1f}×" if times >= 0.1 else f"{times:.2f}×"  # just outside: not "0.0×"


def markdown(task_name: str, skill, results, ratios, figures) -> str:
    """report.md: the task's Table II, the learned constraints in words, per-position results with
    every column explained, and the figures."""
    lines = [f"# pbdqp run {task_name}", "", "## Table II (automatic model selection)", "",
             markdown_table(table2_rows(skill), TABLE2_HEADERS), "", legend(TABLE2_HEADERS, TABLE2_COLUMNS)]
    lines += ["", "## Learned constraints", ""] + constraint_lines(ratios, skill)
    headers = result_headers(results)
    at = headers.index("goal err [mm]") + 1
    headers = headers[:at] + ("grasp ok", "goal ok") + headers[at:]
    rows = []
    for r, row in zip(results, result_rows(results)):
        ok = ("-" if r["grasp_reached"] is None else "yes" if r["grasp_reached"] else "no", "yes" if r["goal_reached"] else "no")
        rows.append(row[:at] + ok + row[at:])
    lines += ["", "## Reproductions", "", markdown_table(rows, headers), "", legend(headers, columns(skill))]
    missed = [(r, r["missed"]) for r in results if r.get("missed")]
    if missed:
        lines += ["", "## Not reached", ""] + [f"- {tuple(round(v, 4) for v in r['object_position'][:3])}: {why}" for r, why in missed]
    flagged = [(r, r["diverged"]) for r in results if r.get("diverged")]
    if flagged:
        lines += ["", "## Flagged", ""] + [f"- {tuple(round(v, 4) for v in r['object_position'][:3])}: {why}" for r, why in flagged]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"

"""report.md's fixed points, on a hand-made result: a reach (no hand closes) says '-' under grasp
err and grasp ok beside reached 'yes'; only the columns shown are explained; the learned constraints
in words with their units."""

from learned import learned
from pbdqp.scenes.report import columns, constraint_lines, legend, markdown, outside_cell, result_headers


def reach_result():
    return {"object_position": [0.1, -0.05, 0.0], "H_mean": 3.5, "grasp_distance": {"r_hand": None}, "grasp_reached": None,
            "goal_distance": {"r_hand": 0.002}, "goal_reached": True, "limits_respected": True, "reached": True,
            "extrapolation": {}, "delay": 0.0, "moments": []}


def test_a_reach_has_no_grasp_to_say_no_about():
    _, skill = learned("chess")
    text = markdown("reach", skill, [reach_result()], {"hand_at_end": 0.05}, [])
    table = [line for line in text.splitlines() if line.startswith("| 0.1 |")]
    headers = next(line for line in text.splitlines() if line.startswith("| object x [m]"))
    cells = dict(zip([h.strip() for h in headers.strip("|").split("|")], [c.strip() for c in table[0].strip("|").split("|")]))
    assert cells["grasp err [mm]"] == "-" and cells["grasp ok"] == "-" and cells["reached"] == "yes" and cells["goal ok"] == "yes"
    assert "clearance" not in text and "\n- arm:" not in text  # no column, no word about it
    assert "- at the end: the hand-path spread Σ̂^x is 0.05 of its average" in text and "at the grasp" not in text
    D = sum(m.n_latent for m in skill.models.values())
    assert f"here {D} (the D-1 of θ, x and y)" in text  # what a good mean H is, for this skill


def test_the_legend_explains_exactly_the_columns_shown_and_a_frame_once():
    _, skill = learned("chess")
    r = dict(reach_result(), frames={"goal": {"position": [0.1, 0.2, 0.0]}}, clearance=0.012)
    headers = result_headers([r])
    text = legend(headers, columns(skill))
    assert text.count("\n- goal x, y, z: ") + text.startswith("- goal x, y, z: ") == 1 and "- clearance [mm]: " in text
    assert len(text.splitlines()) == len([h for h in headers if h not in ("y [m]", "z [m]", "goal y", "goal z")])
    assert constraint_lines({"hand_object_at_grasp": 0.25, "grasp_step": 40, "hand_at_end": 1.1}, skill)[0].startswith(
        "- at the grasp (step 40 of 100, t = 1.60 s): the hand–object spread Σ̂^y is 0.25 of its average")
    assert outside_cell({"object": {"times": 0.031}}) == "0.03×" and outside_cell({"object": {"times": 1.44}}) == "1.4×"

"""The importer's outlier flags on recordings made wrong on purpose (pbdqp.recordings.perturbations):
each perturbed recording flagged by the evidence that names it, no other flagged; the flags'
statistics worked by hand."""

import numpy as np
import pytest

from pbdqp.recordings import import_recordings
from pbdqp.recordings.importer import read_one
from pbdqp.recordings.outliers import end_distances, outliers, robust_z
from pbdqp.recordings.perturbations import cut_short, end_moved, time_stretched, write_like
from pbdqp.recordings.synthetic import recording_samples, reach_postures


@pytest.fixture(scope="module")
def clean_set(panda):
    """Eight real-like reaches of one task (500 Hz, noise, still periods), as (name, t, θ, onset, end)."""
    rng = np.random.default_rng(11)
    target = panda.clip(panda.rest + np.r_[0.5, 0.3, 0.0, 0.4, 0.0, -0.3, 0.0])  # one reach, its end varied
    starts = panda.clip(panda.rest + rng.uniform(-0.05, 0.05, (8, panda.n_joints)))
    ends = panda.clip(target + rng.uniform(-0.05, 0.05, (8, panda.n_joints)))
    out = []
    for k in range(8):
        t, theta, onset, stop = recording_samples(rng, starts[k], ends[k], duration=rng.uniform(3.6, 4.4),
                                                  still=(rng.uniform(0.4, 0.8), rng.uniform(0.4, 0.8)))
        order = np.argsort(t, kind="stable")
        out.append((f"demo_{k}.bag", t[order], theta[order], onset, stop))
    return out


def imported(recordings, panda, folder):
    folder.mkdir(parents=True, exist_ok=True)
    files = [write_like(folder / name, t, theta, panda) for name, t, theta, *_ in recordings]
    return import_recordings("reach", files, panda, objects="end", write=False)


def test_an_unperturbed_set_has_no_flag_and_each_perturbation_is_flagged_by_its_evidence(clean_set, panda, tmp_path):
    assert imported(clean_set, panda, tmp_path / "clean").flags == {}
    name, t, theta, onset, stop = clean_set[3]
    t_moved, theta_moved, shift = end_moved(panda, t, theta, onset, stop, [0.0, 0.35, 0.0])
    assert np.linalg.norm(shift) > 0.3  # the hand ends that far from where it did
    other_rng = np.random.default_rng(5)
    start, _ = reach_postures(panda, other_rng, 1, start_spread=0.05)
    other_end = panda.clip(panda.rest + np.r_[1.2, 0.6, 0.0, 0.9, np.zeros(panda.n_joints - 4)])
    t_other, theta_other, *_ = recording_samples(other_rng, start[0], other_end, duration=4.0, still=(0.5, 0.5))
    order = np.argsort(t_other, kind="stable")
    cases = {
        "end": [(name, t_moved, theta_moved)],
        "cut": [(name, *cut_short(panda, t, theta, onset, stop, 0.55))],
        "stretched": [(name, *time_stretched(t, theta, 2.0))],
        "other": [("other_task.bag", t_other[order], theta_other[order])],
    }
    evidence = {"end": ("end: ",), "cut": ("end: ", "timing: "), "stretched": ("timing: ",), "other": ("path: ", "end: ")}
    for case, replaced in cases.items():
        recordings = [r for r in clean_set if r[0] != name] + replaced if case != "other" else clean_set + replaced
        result = imported(recordings, panda, tmp_path / case)
        flagged = replaced[0][0]
        assert set(result.flags) == {flagged}, (case, result.flags)  # that one, and no other
        assert any(reason.startswith(evidence[case]) for reason in result.flags[flagged]), (case, result.flags)
        row = next(r for r in result.rows() if r[0] == flagged)
        assert row[-1].startswith(result.flags[flagged][0][:12])  # the import table says it


def test_cut_short_stops_at_that_fraction_of_the_hands_path(clean_set, panda):
    name, t, theta, onset, stop = clean_set[0]
    x = panda.hands(theta[(t >= onset) & (t <= stop)])[:, :3]
    whole = np.linalg.norm(np.diff(x, axis=0), axis=1).sum()
    t_cut, theta_cut = cut_short(panda, t, theta, onset, stop, 0.4)
    part = panda.hands(theta_cut[t_cut >= onset])[:, :3]
    assert np.linalg.norm(np.diff(part, axis=0), axis=1).sum() == pytest.approx(0.4 * whole, rel=0.02)


def test_the_flags_statistics_worked_by_hand():
    # robust z: the others' median 2, their MAD 1 → scale 1.4826; 10 lies 8 / 1.4826 = 5.4 away
    z = robust_z(np.array([1.0, 2.0, 3.0, 10.0]))
    assert z[3] == pytest.approx(8 / 1.4826)
    # end distances: each end from the median of the others'
    ends = np.array([[[0, 0, 0]], [[1, 0, 0]], [[2, 0, 0]], [[0, 5, 0]]], float)
    assert end_distances(ends)[3] == pytest.approx(np.hypot(1.0, 5.0))
    # fewer than four recordings: no majority, nothing flagged
    assert outliers(["a", "b", "c"], [1, 1, 9], ends[:3], np.zeros((3, 5, 1, 3))) == {}


def test_trimming_cuts_only_stillness_and_says_how_far_the_hand_moved_in_what_it_cut(clean_set, panda, tmp_path):
    """A still start and end (the recording's own noise) are cut and the motion kept: the kept part
    starts and ends within 2 mm of where the hand is when the motion starts and ends; a slow final
    approach (20 mm/s over its last 0.5 s) is kept whole."""
    name, t, theta, onset, stop = clean_set[1]
    path = write_like(tmp_path / name, t, theta, panda)
    r = read_one(path, panda)
    x = panda.hands(theta)[:, :3]
    at = lambda when: x[np.argmin(np.abs(t - when))]  # noqa: E731
    assert np.linalg.norm(r.x[0, :3] - at(onset)) < 2e-3 and np.linalg.norm(r.x[-1, :3] - at(stop)) < 2e-3
    assert r.trim.still_start > 0.2 and r.trim.still_end > 0.2 and max(r.cut_travel) < 2e-3
    # a slow approach: the last 0.5 s creep along the joint-space line at the hand's 20 mm/s, no still end
    J = panda.jacobian(theta[-1])[:3]
    direction = np.linalg.pinv(J) @ np.array([0.02, 0.0, 0.0])  # rad/s for 20 mm/s of the hand
    tail = np.arange(1, 251) / 500.0
    t_slow = np.r_[t[t <= stop], stop + tail]
    theta_slow = np.vstack([theta[t <= stop], theta[t <= stop][-1] + tail[:, None] * direction])
    r = read_one(write_like(tmp_path / "slow.bag", t_slow, theta_slow, panda), panda)
    assert np.linalg.norm(r.x[-1, :3] - panda.hands(theta_slow[-1])[:3]) < 2e-3  # the approach kept to its end


def test_a_noisy_sensors_jitter_is_not_taken_for_motion(clean_set, panda, tmp_path):
    """Joint noise of 1.5 mrad (about a millimetre at the hand, beyond the 1 mm floor): the thresholds
    rise to four times the noise the recording itself shows, so its still periods are still cut
    (with fixed thresholds nothing would be: every sample would leave the rest), and the kept part
    starts and ends where the hand is at the motion's true onset and end within that noise."""
    rng = np.random.default_rng(4)
    start, end = clean_set[2][2][0], clean_set[2][2][-1]
    t, theta, onset, stop = recording_samples(rng, start, end, duration=4.0, still=(1.0, 1.0), noise=1.5e-3)
    order = np.argsort(t, kind="stable")
    t, theta = t[order], theta[order]
    x = panda.hands(theta)[:, :3]
    jitter = float(np.linalg.norm(x[t < 0.9] - x[t < 0.9].mean(axis=0), axis=1).std())  # at rest, by hand
    assert 4 * jitter > 1e-3  # beyond the 1 mm floor
    r = read_one(write_like(tmp_path / "noisy.bag", t, theta, panda), panda)
    assert r.trim.still_start > 0.4 and r.trim.still_end > 0.4  # the still periods (1 s each) cut
    clean = lambda when: panda.hands(start + (end - start) * float(np.clip((when - onset) / (stop - onset), 0, 1)))[:3]  # noqa: E731
    assert np.linalg.norm(r.x[0, :3] - clean(onset)) < 8 * jitter and np.linalg.norm(r.x[-1, :3] - clean(stop)) < 8 * jitter

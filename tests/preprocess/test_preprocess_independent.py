"""Pre-processing judged on data mimic did not make, and on the stamp regimes real drivers write.

* sessions of the independent generator (``shared/tools/independent_session.py``: its own motion
  model, net, bursty stamp delivery and noise), pre-processed with no config, against its truth;
* the clock model on bursty arrival stamps written here from first principles (frames on a camera
  lattice, delivered in bursts of one to three, a few ms of latency, dropped frames): one clock
  whatever the burst share, capture times recovered; where latency jitter exceeds what a lattice
  can explain, bursts are undone and the stamps kept;
* a forward-filled grid (exact repeats) and pre-cut windows.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mimic.preprocess import preprocess
from mimic.preprocess.split import split_windows
from mimic.recording.clock import analyse_clock, deburst, recover_capture_clock, typical_gap
from mimic.recording.model import BodyTrack
from mimic.recording.stale import drop_repeats
from tests.conftest import REPO, in_ci

TOOLS = REPO.parent / "shared" / "tools"
GENERATOR = TOOLS / "independent_session.py"


def _require_generator() -> Path:
    if GENERATOR.exists():
        return GENERATOR
    why = f"independent generator not found at {GENERATOR} (shared/tools beside the clone)"
    if in_ci():
        pytest.fail(why, pytrace=False)
    pytest.skip(why)


def _generate(tmp_path: Path, seed: int, *opts: str, demos: int = 8) -> tuple[Path, dict]:
    gen = _require_generator()
    bag = tmp_path / "s.bag"
    cmd = [sys.executable, str(gen), str(bag), "--seed", str(seed), "--demos", str(demos), *opts]
    subprocess.run(cmd, check=True, capture_output=True)
    return bag, json.loads(Path(f"{bag}.truth.json").read_text())


def _score(demos, truth) -> dict[str, float]:
    """Kept / lost valid throws, invalid ones kept, target and release errors against the truth."""
    terr, rerr, lost, bad = [], [], 0, 0
    for t in truth["demos"]:
        d = min(demos, key=lambda x: abs(x.start_time - t["start_time"]), default=None)
        found = d is not None and abs(d.start_time - t["start_time"]) < 0.3
        if t["status"] != "valid":
            bad += bool(found and d.ok)
            continue
        if not (found and d.ok):
            lost += 1
            continue
        terr.append(float(np.linalg.norm(np.subtract(d.target[:2], t["target"][:2]))))
        rerr.append(abs(d.release_time - t["release_time"]))
    return {
        "lost": lost,
        "bad_kept": bad,
        "target_median": float(np.median(terr)),
        "target_worst": float(np.max(terr)),
        "release_median": float(np.median(rerr)),
        "release_worst": float(np.max(rerr)),
    }


@pytest.mark.parametrize(
    "seed, opts",
    [
        (9101, ("--msg", "pose", "--rate", "120")),
        (9102, ("--msg", "odom", "--rate", "240", "--yaw", "45")),
        (9103, ("--msg", "pose", "--rate", "360", "--names", "Hand,PET,Bin", "--prefix", "/v/{}")),
        # 60 Hz: bursts next to dropped frames misplaced samples a frame (the object seemed to
        # leave the hand and come back), and the hand's turn stopping at release flattened the
        # velocity match (release 126-175 ms off before both fixes)
        (9104, ("--msg", "odom", "--rate", "60", "--yaw", "10")),
    ],
)
def test_independent_sessions_meet_the_aims_with_no_config(tmp_path, seed, opts):
    bag, truth = _generate(tmp_path, seed, *opts)
    res = preprocess([bag], figures=False)
    s = _score(res.demos, truth)
    assert s["lost"] == 0 and s["bad_kept"] == 0, (s, [d.reason for d in res.demos if not d.ok])
    assert s["target_median"] <= 0.02 and s["target_worst"] <= 0.06, s
    assert s["release_median"] <= 0.012 and s["release_worst"] <= 0.035, s


# --- the clock on bursty arrival stamps -------------------------------------------------------


def _bursty(rate: float, seconds: float, seed: int, latency=(0.001, 0.004), bodies: int = 3):
    """Capture times on a ``rate`` lattice and their arrival stamps per body: 1 % of frames
    dropped, frames delivered in bursts of 1-3 (held ones 20 us apart), ``latency`` added."""
    rng = np.random.default_rng(seed)
    frames = np.arange(int(seconds * rate)) / rate + 1000.0
    out = []
    for _ in range(bodies):
        cap = frames[rng.random(len(frames)) > 0.01]
        arr = np.empty_like(cap)
        i = 0
        while i < len(cap):
            n = int(rng.integers(1, 4))
            last = cap[min(i + n, len(cap)) - 1] + rng.uniform(*latency)
            arr[i : i + n] = last + np.arange(len(arr[i : i + n])) * 2e-5
            i += n
        out.append((cap, np.maximum.accumulate(arr)))
    return out


def _track(name: str, times: np.ndarray) -> BodyTrack:
    n = len(times)
    pos = np.column_stack([np.sin(times), np.cos(times), np.full(n, 1.0)])
    return BodyTrack(
        name=name, times=times, positions=pos, orientations=np.tile([0, 0, 0, 1.0], (n, 1))
    )


@pytest.mark.parametrize("rate", [60.0, 120.0, 240.0])
def test_bursts_of_one_to_three_frames_are_one_clock_and_the_capture_times_return(rate):
    streams = _bursty(rate, 60.0, seed=int(rate))
    gaps = np.diff(streams[0][1])
    assert 0.4 < np.mean(gaps < 1e-3) < 0.6  # about half of all gaps are bursts: the median lies
    tracks = {f"b{j}": _track(f"b{j}", arr) for j, (_, arr) in enumerate(streams)}
    report, fits = analyse_clock(list(tracks.values()))
    assert len(fits) == 1 and report.kind == "arrival", report.describe()
    assert report.rate_hz == pytest.approx(rate, rel=1e-5)
    out, report = recover_capture_clock(tracks)
    assert "capture clock" in report.action
    for j, (cap, _) in enumerate(streams):
        err = out[f"b{j}"].times - cap
        assert np.mean(np.abs(err - np.median(err)) < 0.25 / rate) > 0.98


def test_latency_jitter_beyond_a_lattice_keeps_the_stamps_and_undoes_the_bursts():
    rate = 360.0
    streams = _bursty(rate, 30.0, seed=3)
    tracks = {f"b{j}": _track(f"b{j}", arr) for j, (_, arr) in enumerate(streams)}
    report, fits = analyse_clock(list(tracks.values()))
    assert len(fits) == 1 and report.kind == "irregular" and report.drift_ppm is None
    assert report.rate_hz == pytest.approx(rate, rel=0.03)  # the mean frame spacing
    assert report.jitter_s is not None and 0.5e-3 < report.jitter_s < 2e-3  # latency 1-4 ms
    out, report = recover_capture_clock(tracks)
    assert "spaced one frame apart" in report.action
    for j, (cap, arr) in enumerate(streams):
        before = np.abs(arr - cap - np.median(arr - cap))
        after = np.abs(out[f"b{j}"].times - cap - np.median(out[f"b{j}"].times - cap))
        assert np.percentile(after, 90) < 0.5 * np.percentile(before, 90)


def test_deburst_spaces_held_samples_a_period_apart_and_keeps_on_time_ones():
    s = np.array([0.0, 0.010, 0.03, 0.03002, 0.03004, 0.04])
    out = deburst(s, 0.01)
    np.testing.assert_allclose(out, [0.0, 0.010, 0.01004, 0.02004, 0.03004, 0.04], atol=1e-9)
    assert np.all(np.diff(out) > 0)


def test_typical_gap_ignores_bursts_and_cuts():
    s = np.r_[np.arange(0, 10, 0.01), np.arange(20, 30, 0.01)]
    bursty = np.sort(np.r_[s, s[::3] + 1e-5])  # a third of the frames come twice
    assert typical_gap(s) == pytest.approx(0.01, rel=1e-3)
    assert typical_gap(bursty) == pytest.approx(0.01 * len(s) / len(bursty), rel=1e-2)


# --- forward fill and pre-cut windows ---------------------------------------------------------


def test_exact_repeats_are_a_forward_fill_and_are_dropped():
    t = np.arange(300) * 0.01
    shown = (np.arange(300) // 4) * 0.04  # a new pose every 40 ms, held on a 100 Hz grid
    pos = np.column_stack([shown, 2 * shown, np.ones_like(t)])
    tr = BodyTrack("tool", t, pos, np.tile([0, 0, 0, 1.0], (len(t), 1)))
    out, rep = drop_repeats(tr)
    assert rep.filled and rep.grid_step_s == pytest.approx(0.01)
    assert rep.distinct_rate_hz == pytest.approx(25.0, rel=0.05)
    assert "100 Hz grid, 25 Hz distinct samples" in rep.describe()
    assert len(out.times) == len(np.unique(shown))
    np.testing.assert_allclose(out.times, t[::4], atol=1e-9)  # where each pose first appeared
    # a noisy (real) track has no exact repeats and is returned as it is
    noisy = BodyTrack("tool", t, pos + np.random.default_rng(0).normal(0, 1e-4, pos.shape),
                      tr.orientations)  # fmt: skip
    same, rep2 = drop_repeats(noisy)
    assert not rep2.filled and len(same.times) == len(t)
    # a body that never moves is static, not filled: it keeps every sample
    still = BodyTrack("net", t, np.ones((len(t), 3)), tr.orientations)
    kept, rep3 = drop_repeats(still)
    assert not rep3.filled
    np.testing.assert_allclose(kept.times, t)


def test_windows_are_the_tracked_stretches_between_gaps():
    times = np.r_[
        np.arange(0, 1.5, 0.01), 4.0, np.arange(10, 11.5, 0.01), np.arange(12, 12.2, 0.01)
    ]
    tracked = np.isfinite(times)
    tracked[np.searchsorted(times, 4.0)] = False  # the one grid point inside a skipped gap
    tracked[50:53] = False  # a short loss inside the first window
    segs = split_windows(times, tracked, gap_s=0.5, min_s=0.5)
    assert [(times[s.rest_start], round(times[s.end - 1], 2)) for s in segs] == [
        (0.0, 1.49),
        (10.0, 11.49),
    ]
    assert all(s.rest_end == s.rest_start and not s.last for s in segs)


# --- the paper's regime and a tumbling bottle (simulator families built to their descriptions) --


def _family(tmp_path: Path, family: str, n: int, seed: int):
    from mimic.mocap_sim import simulate_to_file
    from mimic.mocap_sim.families import family_options

    opts = family_options(family)
    opts.pop("fmt", None)
    path = tmp_path / f"{family}.bag"
    truth = simulate_to_file(path, n, seed=seed, **opts)
    return path, truth


def test_paper_like_session_is_split_by_windows_and_keeps_its_throws(tmp_path):
    path, truth = _family(tmp_path, "paper", 24, seed=501)
    res = preprocess([path], figures=False)
    f = res.summary["files"][0]
    assert f["split"] == "windows" and f["clock"]["kind"] == "filled"
    valid = [t for t in truth["demos"] if t["status"] == "valid"]
    s = _score(res.demos, truth)
    assert s["bad_kept"] == 0
    assert s["lost"] <= max(2, round(0.1 * len(valid))), [d.reason for d in res.demos if not d.ok]
    kept = [d for d in res.demos if d.ok]
    tail = [d.extra["flight_tail_error_m"] for d in kept if d.extra["flight_tail_error_m"]]
    assert np.median(tail) <= 0.03
    assert all(d.extra["target_sigma_m"] is not None for d in kept)
    assert res.summary["trust"]["flight_tail_error_m"]["median"] == pytest.approx(np.median(tail))


def test_a_tumbling_bottles_targets_are_where_its_centre_of_mass_lands(tmp_path):
    path, truth = _family(tmp_path, "tumbling", 12, seed=502)
    res = preprocess([path], figures=False)
    o = res.summary["files"][0]["pivot_offset_m"]
    true_o = truth["tumble"]["com_offset"]
    assert o is not None and np.linalg.norm(np.subtract(o, true_o)) < 0.01
    s = _score(res.demos, truth)
    assert s["lost"] == 0 and s["target_median"] <= 0.02, s
    # off: the tracked point is taken for the centre of mass, and the targets move
    from mimic.preprocess.config import SessionConfig

    blind = preprocess([path], SessionConfig.model_validate({"target": {"pivot": "off"}}),
                       figures=False)  # fmt: skip
    assert blind.summary["files"][0]["pivot_offset_m"] is None
    assert _score(blind.demos, truth)["target_median"] > s["target_median"]


def test_a_long_tracking_loss_keeps_the_frames_after_it_in_place():
    # one body lost for a second (an occluded flight): its samples after the loss must not be
    # counted back into the gap (they were, once: 100 levels placed one by one)
    streams = _bursty(120.0, 30.0, seed=7)
    cap, arr = streams[1]
    gone = (cap > 1010.0) & (cap < 1011.0)
    streams[1] = (cap[~gone], arr[~gone])
    tracks = {f"b{j}": _track(f"b{j}", a) for j, (_, a) in enumerate(streams)}
    out, report = recover_capture_clock(tracks)
    assert "capture clock" in report.action
    err = out["b1"].times - streams[1][0]
    times = out["b1"].times - np.median(err)  # less the constant latency no stamp reveals
    assert not np.any((times > 1010.0 + 1.5 / 120) & (times < 1011.0 - 1.5 / 120))
    assert np.mean(np.abs(err - np.median(err)) < 0.25 / 120) > 0.98


def test_inspect_says_a_recording_is_forward_filled(tmp_path):
    from typer.testing import CliRunner

    from mimic.cli import app

    path, _ = _family(tmp_path, "paper", 4, seed=503)
    res = CliRunner().invoke(app, ["inspect", "--json", str(path)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)[0]
    assert "100 Hz grid" in out["forward_fill"] and "distinct samples" in out["forward_fill"]
    assert all(b["forward_filled"] and 15 < b["distinct_rate_hz"] < 40 for b in out["bodies"])
    table = CliRunner().invoke(app, ["inspect", str(path)])
    assert "forward-filled" in table.output


def test_one_file_per_demonstration_in_the_papers_csv_layout(tmp_path):
    """The paper's scripts wrote one CSV per demonstration (time + <Body>.position/orientation
    columns, a 100 Hz forward-filled grid): each file is one window."""
    from mimic.recording import read_recording
    from mimic.recording.paper_csv import write_paper_csv

    path, truth = _family(tmp_path, "paper", 6, seed=504)
    rec = read_recording(path)
    names = {"effector": "TrashPickup", "object": "Bottle", "net": "CatchNet"}
    files = []
    for i, t in enumerate(truth["demos"]):
        parts = []
        for role, name in names.items():
            tr = rec.bodies[truth["topics"][role]]
            sel = (tr.times >= t["window_start"] - 1e-6) & (tr.times <= t["window_end"] + 1e-6)
            parts.append(BodyTrack(name, tr.times[sel], tr.positions[sel], tr.orientations[sel]))
        f = tmp_path / f"throw_{i:02d}.csv"
        write_paper_csv(f, parts)
        files.append(f)
    res = preprocess(files, figures=False)
    assert all(f["split"] == "windows" for f in res.summary["files"])
    assert [f["found"] for f in res.summary["files"]] == [1] * len(files)
    s = _score(res.demos, truth)
    assert s["bad_kept"] == 0 and s["lost"] <= 1, [d.reason for d in res.demos if not d.ok]

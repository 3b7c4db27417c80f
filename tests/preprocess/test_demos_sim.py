"""Pre-processing checked against the simulator's ground truth, end to end through real files."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.dataset import load_dataset
from mimic.errors import DatasetError, RecordingError
from mimic.features import FEATURES
from mimic.mocap_sim import sim_config, simulate_session, simulate_to_file
from mimic.preprocess import SessionConfig, preprocess
from mimic.preprocess.pipeline import analyse_recording
from mimic.recording.model import BodyTrack

ROLES = ("effector", "object", "net")
#: Documented tolerances (docs/preprocessing.md): release time, and target on the plane (x, y)
#: for the drag fit (default) and the paper's parabola (which drag makes land too far).
RELEASE_TOL_S = 0.020
DRAG_TOL_M = 0.01
PARABOLA_TOL_M = 0.35  # the flight now ends before the net: the parabola extrapolates further


def _match(demos, truth):
    """Pairs (found demo, truth demo) matched by motion start time (within 0.3 s)."""
    pairs = []
    for d in demos:
        best = min(truth["demos"], key=lambda t: abs(t["motion_start"] - d.start_time))
        assert abs(best["motion_start"] - d.start_time) < 0.3, d.id
        pairs.append((d, best))
    return pairs


def _check_against_truth(demos, truth):
    pairs = _match(demos, truth)
    assert len(pairs) == len(truth["demos"])  # every demonstration found, none invented
    assert len({t["index"] for _, t in pairs}) == len(pairs)
    errs = {"drag": [], "parabola": []}
    for d, t in pairs:
        if t["kind"] == "aborted":
            assert not d.ok and d.extra["reason_code"] == "no_release", d.reason
            continue
        if t["kind"] == "flight_occluded":
            assert not d.ok and d.extra["reason_code"] == "flight_occluded", d.reason
            continue
        assert d.ok, d.reason
        assert abs(d.release_time - t["release_time"]) < RELEASE_TOL_S, d.id
        assert abs(d.extra["net_passed_time"] - t["net_passed_time"]) < 0.01
        for m in errs:
            errs[m].append(np.linalg.norm(np.subtract(d.extra[f"target_{m}"][:2], t["target"][:2])))
        assert d.target == d.extra["target_drag"]  # default method
        assert d.target[2] == truth["target_plane_z"]
        np.testing.assert_allclose(d.origin, t["start_position"], atol=0.01)
        np.testing.assert_allclose(
            d.extra["target_relative"], np.subtract(d.target, d.origin), atol=1e-12
        )
    assert max(errs["drag"]) < DRAG_TOL_M
    assert max(errs["parabola"]) < PARABOLA_TOL_M
    assert np.median(errs["parabola"]) > 5 * np.median(errs["drag"])
    return errs


@pytest.fixture(scope="session")
def compact_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("compact") / "compact.bag"
    truth = simulate_to_file(
        out, 8, seed=11, style="compact", aborted_fraction=0.125, occluded_fraction=0.125
    )
    return out, truth


@pytest.fixture(scope="session")
def compact_result(compact_bag, tmp_path_factory):
    path, _ = compact_bag
    out = tmp_path_factory.mktemp("ds") / "dataset"
    return preprocess([path], out=out, seed=4, figures=False), out


def test_compact_bag_matches_truth(compact_result, compact_bag):
    result, out = compact_result
    _, truth = compact_bag
    assert {t["kind"] for t in truth["demos"]} == {"ok", "aborted", "flight_occluded"}
    _check_against_truth(result.demos, truth)
    assert result.summary["rejected"] == {"flight_occluded": 1, "no_release": 1}
    assert result.summary["kept"] == 6 and result.summary["found"] == 8


def test_dataset_on_disk(compact_result):
    result, out = compact_result
    ds = load_dataset(out)
    meta = json.loads((out / "dataset.json").read_text())
    assert meta["config"] == SessionConfig().model_dump(mode="json")
    assert [d["id"] for d in meta["demos"]] == [f"compact:{i:03d}" for i in range(8)]
    for d in meta["demos"]:
        assert {"id", "source", "start_time", "release_time", "target", "status", "split"} <= set(d)
        assert (d["status"] == "ok") == (d["split"] in ("train", "val"))
        if d["status"] == "rejected":
            assert d["reason"]
    steps = pd.read_parquet(out / "steps.parquet")
    assert list(steps.columns) == ["demo", "step", *FEATURES]
    for info in ds.kept():
        seq = ds.sequence(info.id)
        r = info.extra["release_step"]
        assert seq[r, 8] == 1 and seq[r - 1, 8] == 0 and np.all(seq[r:, 8] == 1)
        assert np.allclose(seq[0, 1:4], 0) and np.allclose(seq[:, 0], np.arange(len(seq)) / 100)
        assert np.allclose(seq[:, 9:12], info.extra["target_relative"])
        assert np.all(np.einsum("ij,ij->i", seq[1:, 4:8], seq[:-1, 4:8]) > 0)  # one hemisphere
        assert 0.5 < len(seq) / 100 < 3.0
    assert len(ds.kept("val")) == 1 and len(ds.kept("train")) == 5
    with pytest.raises(DatasetError, match="already exists"):
        preprocess([result.demos[0].source], out=out)


@pytest.fixture(scope="session")
def wide_session():
    return simulate_session(sim_config(demos=6, seed=5, style="wide"))


def _tracks(session):
    return {r: session.tracks[session.truth["topics"][r]] for r in ROLES}


def test_wide_session_matches_truth(wide_session):
    rec = analyse_recording(_tracks(wide_session), SessionConfig(), "wide.bag")
    _check_against_truth([d.info for d in rec.demos], wide_session.truth)


def test_parabola_method_is_selectable(wide_session):
    cfg = SessionConfig()
    cfg.target.method = "parabola"
    rec = analyse_recording(_tracks(wide_session), cfg, "wide.bag")
    assert all(d.info.target == d.info.extra["target_parabola"] for d in rec.demos if d.info.ok)


def _copy(tr: BodyTrack, **kw) -> BodyTrack:
    args = dict(name=tr.name, times=tr.times, positions=tr.positions, orientations=tr.orientations)
    args.update(kw)
    return BodyTrack(**args)


def test_zero_poses_and_bad_stamps_are_cleaned(wide_session):
    tracks = _tracks(wide_session)
    e = tracks["effector"]
    p, q, t = e.positions.copy(), e.orientations.copy(), e.times.copy()
    p[1000:1003] = 0.0  # driver publishes zeros when tracking is lost
    q[1000:1003] = 0.0
    order = np.arange(len(t))
    order[2000], order[2001] = 2001, 2000  # two stamps out of order
    dup = np.r_[order[:3000], 2999, order[3000:]]  # and a duplicate
    tracks["effector"] = _copy(e, times=t[dup], positions=p[dup], orientations=q[dup])
    rec = analyse_recording(tracks, SessionConfig(), "wide.bag")
    text = " ".join(rec.warnings)
    assert "all-zero" in text and "out of order" in text and "duplicate" in text
    _check_against_truth([d.info for d in rec.demos], wide_session.truth)


def test_cut_off_net_not_passed_and_no_plane_crossing(wide_session):
    truth = wide_session.truth
    last = truth["demos"][-1]
    t_cut = last["release_time"] + 0.1
    cut = {}
    for r, tr in _tracks(wide_session).items():
        m = tr.times < t_cut
        cut[r] = _copy(
            tr, times=tr.times[m], positions=tr.positions[m], orientations=tr.orientations[m]
        )
    rec = analyse_recording(cut, SessionConfig(), "cut.bag")
    codes = [d.code for d in rec.demos]
    assert codes == ["ok"] * 5 + ["cut_off"]

    tracks = _tracks(wide_session)
    net = tracks["net"]
    tracks["net"] = _copy(net, positions=net.positions - [10.0, 0.0, 0.0])  # net far away
    rec = analyse_recording(tracks, SessionConfig(), "far.bag")
    assert [d.code for d in rec.demos] == ["net_not_passed"] * 6

    cfg = SessionConfig()
    cfg.target.plane_z = 3.0  # above every flight's apex
    rec = analyse_recording(_tracks(wide_session), cfg, "high.bag")
    assert [d.code for d in rec.demos] == ["no_plane_crossing"] * 6


def test_cli_on_bag_and_a_file_missing_a_body(compact_bag, tmp_path, wide_session):
    from mimic.recording.rosbag_write import write_bag

    path, truth = compact_bag
    partial = tmp_path / "partial.bag"
    tracks = _tracks(wide_session)
    write_bag(partial, [tracks["effector"], tracks["object"]])  # no net topic
    out = tmp_path / "ds"
    res = CliRunner().invoke(
        app,
        ["preprocess", str(path), str(partial), "--out", str(out), "--seed", "1", "--no-figures"],
    )
    assert res.exit_code == 0, res.output
    assert "no_release" in res.output and "flight_occluded" in res.output
    assert "partial.bag" in res.output and "1 of 2" in res.output
    summary = json.loads((out / "summary.json").read_text())
    bad = [f for f in summary["files"] if f["status"] != "ok"]
    assert len(bad) == 1 and "CatchNet" in bad[0]["reason"]
    ds = load_dataset(out)
    assert len(ds.kept()) == 6
    res = CliRunner().invoke(app, ["preprocess", str(path), "--out", str(out)])
    assert res.exit_code == 1 and "already exists" in res.output


def test_cli_on_motive_csv_with_figures(tmp_path):
    csv = tmp_path / "take.csv"
    truth = simulate_to_file(csv, 3, seed=7, style="compact", fmt="motive-csv")
    out = tmp_path / "ds"
    res = CliRunner().invoke(app, ["preprocess", str(csv), "--out", str(out)])
    assert res.exit_code == 0, res.output
    ds = load_dataset(out)
    _check_against_truth(ds.demos, truth)
    figs = sorted(p.name for p in (out / "figures").iterdir())
    assert figs == ["take_000.png", "take_001.png", "take_002.png", "targets.png"]
    assert all((out / "figures" / f).stat().st_size > 10_000 for f in figs)


def test_bad_config_is_one_line_error(tmp_path, compact_bag):
    cfg = tmp_path / "s.toml"
    cfg.write_text("[target]\nplane = 1\n")
    res = CliRunner().invoke(
        app, ["preprocess", str(compact_bag[0]), "--config", str(cfg), "--out", str(tmp_path / "o")]
    )
    assert res.exit_code == 1 and "plane" in res.output
    assert not (tmp_path / "o").exists()


def test_unreadable_files_only_is_an_error(tmp_path):
    bad = tmp_path / "notes.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(RecordingError, match="no recording could be read"):
        preprocess([bad], out=tmp_path / "ds")
    assert not (tmp_path / "ds").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".ds")]  # no temp leftovers

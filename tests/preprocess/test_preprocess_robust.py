"""Pre-processing on sessions that differ from the simulator's defaults (issue 10).

Every session here is written to a real file by ``mimic simulate``'s families (arrival-time
stamps, nets that catch before the target plane and let the bottle slide or drop, per-throw drag,
another datum and throw direction, 60-360 Hz) with seeds the defaults were not tuned on, and read
back with no session config, as a new user would.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.dataset import load_dataset
from mimic.errors import ConfigError, MimicError
from mimic.mocap_sim import sim_config, simulate_session, simulate_to_file
from mimic.mocap_sim.families import family_options
from mimic.preprocess import SessionConfig, preprocess
from mimic.preprocess.config import load_session_config
from mimic.preprocess.events import drag_deviation
from mimic.preprocess.pipeline import analyse_recording, infer_roles
from mimic.preprocess.target import drag_bounds, shrink_drag
from mimic.recording.clock import analyse_clock, recover_capture_clock

#: Tolerances held on these sessions (docs/preprocessing.md): release, final target (x, y).
RELEASE_TOL_S = 0.020
TARGET_TOL_M = 0.05
K_BOUNDS = drag_bounds((4.0, 30.0), 9.81)


def _write(tmp_path, family: str, n: int, seed: int, **extra):
    opts = family_options(family) | extra
    suffix = {"ros1": ".bag", "ros2": "", "ros2-mcap": ".mcap", "motive-csv": ".csv"}
    path = tmp_path / f"{family}{suffix.get(opts['fmt'], '.' + opts['fmt'])}"
    truth = simulate_to_file(path, n, seed=seed, **opts)
    return path, truth


def _check(infos, truth, release_tol=RELEASE_TOL_S, target_tol=TARGET_TOL_M, may_lose=0):
    """Every valid throw kept within the tolerances (but ``may_lose`` rejected as
    release_unexplained: the 60 Hz, 1 mm-noise family loses about one in 26), every invalid
    one rejected."""
    lost = 0
    for t in truth["demos"]:
        d = min(infos, key=lambda x: abs(x.start_time - t["motion_start"]))
        assert abs(d.start_time - t["motion_start"]) < 0.3
        if t["kind"] != "ok":
            assert not d.ok, (d.id, t["kind"])
            continue
        if not d.ok and d.extra.get("reason_code") == "release_unexplained" and lost < may_lose:
            lost += 1
            continue
        assert d.ok, d.reason
        assert abs(d.release_time - t["release_time"]) < release_tol, d.id
        miss = np.linalg.norm(np.subtract(d.target[:2], t["target"][:2]))
        assert miss < target_tol, (d.id, miss)
        # both targets stored whenever a flight exists; the flight ends before the net stops it
        assert d.extra["target_parabola"] is not None and d.extra["target_drag"] is not None
        assert d.extra["freefall"][1] <= t["caught_time"] + 0.02, d.id


# --- 1. a flight segment that is only flight ---------------------------------------------------


def test_drag_model_scores_a_slide_down_the_net_as_not_flight():
    g = 9.81
    v = np.array([[1.2, 0.0, -0.8]])  # constant-speed slide down a slope: a = 0
    assert drag_deviation(np.zeros((1, 3)), v, g, K_BOUNDS)[0] > 5.0
    # a real drag flight (k = 0.15) scores ~0, a drag-free parabola too
    for k in (0.15, K_BOUNDS[0]):
        w = np.array([[3.0, 0.5, 1.0]])
        acc = np.array([[0.0, 0.0, -g]]) - k * np.linalg.norm(w) * w
        assert drag_deviation(acc, w, g, K_BOUNDS)[0] < 1e-9


def test_slide_net_session_gives_flight_targets_not_the_net(tmp_path):
    path, truth = _write(tmp_path, "arrival", 8, seed=31)
    res = preprocess([path], figures=False)
    _check(res.demos, truth)
    # k per throw from the flight, inside the physical range, near each throw's truth
    ks = [(d.extra["drag_k"], t["drag_k"]) for d, t in zip(res.demos, truth["demos"], strict=True)]
    assert all(K_BOUNDS[0] <= k <= K_BOUNDS[1] for k, _ in ks)
    assert np.median([abs(k - kt) for k, kt in ks]) < 0.02


def test_short_flights_before_a_backstop(tmp_path):
    path, truth = _write(tmp_path, "short-slide", 8, seed=32)
    res = preprocess([path], figures=False)
    _check(res.demos, truth)


# --- 2. a fit-quality gate ---------------------------------------------------------------------


def test_a_flight_the_drag_model_does_not_explain_is_rejected_with_its_reason():
    sess = simulate_session(sim_config(demos=3, seed=33, style="compact"))
    tracks = {r: sess.tracks[sess.truth["topics"][r]] for r in ("effector", "object", "net")}
    cfg = SessionConfig()
    ok = analyse_recording(tracks, cfg, "s.bag")
    rms = [d.info.extra["fit_rms"] for d in ok.demos]
    assert all(r < cfg.target.max_fit_rms_m for r in rms)
    # a gate below what the mocap noise leaves: every flight fails it, with its own reason
    cfg.target.max_fit_rms_m = min(rms) / 10
    cfg.target.position_noise_m = min(rms) / 100  # ... and a noise model that claims less
    rec = analyse_recording(tracks, cfg, "s.bag")
    assert [d.code for d in rec.demos] == ["bad_flight_fit"] * 3
    assert all("fit rms" in d.info.reason and d.info.target is None for d in rec.demos)


def test_shrinkage_keeps_identified_throws_and_pools_the_rest():
    k = np.array([0.10, 0.16, 0.13, 0.40])
    s = np.array([0.002, 0.002, 0.002, np.inf])  # the last throw does not identify k
    out, k_s, spread = shrink_drag(k, s, (0.01, 0.6))
    assert k_s == pytest.approx(0.13)
    assert spread > 0.01
    np.testing.assert_allclose(out[:3], k[:3], atol=0.002)  # well identified: their own
    assert out[3] == pytest.approx(k_s)  # unidentified: the session's
    same, k_same, spread0 = shrink_drag(np.array([0.15, 0.151, 0.149]), np.full(3, 0.01), (0, 1))
    assert spread0 == 0.0 and np.allclose(same, k_same)  # no real spread: all pooled


# --- 3. release from evidence, within 20 ms (checked in _check above) ---------------------------


def test_rotated_session_finds_datum_axis_and_roles_without_config(tmp_path):
    path, truth = _write(tmp_path, "rotated", 8, seed=34)
    res = preprocess([path], figures=False)
    f = res.summary["files"][0]
    np.testing.assert_allclose(f["datum_xy"], truth["datum_xy"], atol=0.05)
    assert res.analyses[0].throw_axis == truth["throw_axis"].lstrip("+")
    _check(res.demos, truth, target_tol=0.06, may_lose=1)


# --- 4. a clock model ---------------------------------------------------------------------------


@pytest.mark.parametrize("rate, drift", [(60.0, 0.0), (120.0, 0.0), (240.0, 50.0)])
def test_capture_clock_recovered_from_arrival_stamps(rate, drift):
    sess = simulate_session(
        sim_config(
            demos=3, seed=35, camera_rate_hz=rate, stamp_clock="arrival", clock_drift_ppm=drift
        )
    )
    report, _ = analyse_clock(list(sess.tracks.values()))
    assert report.kind == "arrival"
    assert report.drift_ppm == pytest.approx(drift, abs=5.0)
    out, report = recover_capture_clock(dict(sess.tracks))
    assert "capture clock" in report.action
    for topic, tr in out.items():
        err = tr.times - sess.frame_times[sess.frame_index[topic]]  # the true capture times
        assert np.mean(np.abs(err - np.median(err)) < 0.5 / rate) > 0.97


def test_exposure_stamps_are_classified_and_kept_in_place():
    sess = simulate_session(sim_config(demos=3, seed=36))
    report, _ = analyse_clock(list(sess.tracks.values()))
    assert report.kind == "exposure" and report.rate_hz == pytest.approx(120.0, rel=1e-5)
    out, _ = recover_capture_clock(dict(sess.tracks))
    for topic, tr in out.items():
        assert np.max(np.abs(tr.times - sess.tracks[topic].times)) < 1e-3  # jitter only


def test_inspect_says_which_clock(tmp_path):
    path, _ = _write(tmp_path, "arrival", 3, seed=37)
    res = CliRunner().invoke(app, ["inspect", "--json", str(path)])
    assert res.exit_code == 0, res.output
    clock = json.loads(res.output)[0]["clock"]
    assert clock["kind"] == "arrival" and "capture clock" in clock["action"]


# --- 5. defaults that find the session, or say why not -----------------------------------------


def test_roles_inferred_from_the_motion():
    sess = simulate_session(sim_config(demos=3, seed=38))
    bodies = {n: sess.tracks[t] for n, t in (("a", sess.truth["topics"]["net"]),
                                             ("b", sess.truth["topics"]["object"]),
                                             ("c", sess.truth["topics"]["effector"]))}  # fmt: skip
    assert infer_roles(bodies) == {"effector": "c", "object": "b", "net": "a"}


def test_no_demonstration_is_an_error_naming_the_key(tmp_path):
    path, _ = _write(tmp_path, "default", 3, seed=39)
    cfg = tmp_path / "session.toml"
    cfg.write_text("[split]\ndatum_xy = [5.0, 5.0]\n")
    with pytest.raises(MimicError, match=r"datum_xy"):
        preprocess([path], load_session_config(cfg), figures=False)
    res = CliRunner().invoke(
        app, ["preprocess", str(path), "--config", str(cfg), "--out", str(tmp_path / "ds")]
    )
    assert res.exit_code != 0 and "datum_xy" in res.output
    assert "dwell spots (0.94, 0.32)" in res.output  # what the recording holds
    assert not (tmp_path / "ds").exists()


# --- 6. one resample rate ----------------------------------------------------------------------


def test_a_50_hz_dataset_trains_rolls_out_and_plans_at_50_hz(tmp_path):
    from mimic.policies import TrainConfig, load, train

    cfg = tmp_path / "s.toml"
    cfg.write_text("[resample]\nrate_hz = 50.0\n")
    path, truth = _write(tmp_path, "arrival", 5, seed=40)
    res = preprocess([path], load_session_config(cfg), out=tmp_path / "ds", figures=False)
    ds = res.dataset
    assert ds.rate_hz == 50.0
    assert json.loads((ds.path / "dataset.json").read_text())["rate_hz"] == 50.0
    _check(ds.demos, truth)  # events and targets hold at 50 Hz too
    seq = ds.sequence(ds.kept()[0].id)
    np.testing.assert_allclose(np.diff(seq[:, 0]), 0.02)  # the time signal steps 1/50 s
    run = tmp_path / "run"
    train(ds.path, TrainConfig(model="gru", hidden=16, epochs=2), run)
    policy = load(run)
    assert policy.dt == pytest.approx(0.02)
    init = policy.initial_features(np.array([seq[0, 9:12]]))
    for engine in ("numpy", "torch"):
        traj = policy.rollout(init, 10, engine=engine)
        np.testing.assert_allclose(traj[0, :, 0], np.arange(11) * 0.02)
    plan = policy.plan(seq[0, 9:12], steps=10)
    np.testing.assert_allclose(np.diff(plan.times), 0.02)
    bad = tmp_path / "bad.toml"
    bad.write_text("[resample]\nrate_hz = 1e9\n")
    with pytest.raises(ConfigError, match="rate_hz"):
        load_session_config(bad)


# --- the whole command on every format ---------------------------------------------------------


@pytest.mark.parametrize(
    "family, fmt, extra",
    [
        ("arrival", "ros2", {}),
        ("arrival", "ros2-mcap", {}),
        ("default", "motive-csv", {"y_up": True}),
        ("rotated", "c3d", {}),
    ],
)
def test_preprocess_command_on_every_format(tmp_path, family, fmt, extra):
    path, truth = _write(tmp_path, family, 5, seed=41, fmt=fmt, **extra)
    args = ["preprocess", str(path), "--out", str(tmp_path / "ds"), "--no-figures"]
    if extra.get("y_up"):
        cfg = tmp_path / "zup.toml"
        cfg.write_text("[bodies]\nz_up = true\n")
        args += ["--config", str(cfg)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    ds = load_dataset(tmp_path / "ds")
    _check(ds.demos, truth, target_tol=0.06, may_lose=1)


# --- bad input that used to cost memory or data (issue 12, pre-processing part) ---------------


def _tracks(sess):
    return {r: sess.tracks[sess.truth["topics"][r]] for r in ("effector", "object", "net")}


def test_a_lone_unset_stamp_or_clock_jump_costs_neither_memory_nor_throws():
    from mimic.recording.model import BodyTrack

    sess = simulate_session(sim_config(demos=3, seed=42))
    tracks = _tracks(sess)
    e = tracks["effector"]
    t = e.times.copy()
    t[100] = 0.0  # an unset ROS header
    t[3000] += 1e6  # one sample a million seconds off
    tracks["effector"] = BodyTrack(e.name, t, e.positions, e.orientations)
    rec = analyse_recording(tracks, SessionConfig(), "s.bag")
    span = sess.truth["duration_s"]
    assert len(rec.grid.times) < 1.1 * span * 100  # no grid over the bogus span
    assert any("unset header" in w for w in rec.warnings)
    assert [d.code for d in rec.demos] == ["ok"] * 3


def test_a_recording_in_millimetres_is_refused_naming_the_units():
    from mimic.errors import RecordingError
    from mimic.recording.model import BodyTrack

    sess = simulate_session(sim_config(demos=2, seed=43))
    tracks = {
        r: BodyTrack(tr.name, tr.times, tr.positions * 1000.0, tr.orientations)
        for r, tr in _tracks(sess).items()
    }
    with pytest.raises(RecordingError, match="millimetres"):
        analyse_recording(tracks, SessionConfig(), "mm.bag")


def test_steps_are_read_by_demo_and_step_not_by_row_order(tmp_path):
    import pandas as pd

    path, _ = _write(tmp_path, "default", 3, seed=44)
    ds = preprocess([path], out=tmp_path / "ds", figures=False).dataset
    want = {d.id: ds.sequence(d.id) for d in ds.kept()}
    f = ds.path / "steps.parquet"
    rows = pd.read_parquet(f)
    rows.sample(frac=1.0, random_state=0).to_parquet(f, index=False)  # shuffled rows
    again = load_dataset(ds.path)
    for k, v in want.items():
        np.testing.assert_array_equal(again.sequence(k), v)
    rows.drop(index=5).to_parquet(f, index=False)  # a lost row
    from mimic.errors import DatasetError

    with pytest.raises(DatasetError, match="not 0, 1, 2"):
        load_dataset(ds.path)


def test_two_millimetres_of_mocap_noise(tmp_path):
    """Rests, motion start and free fall adapt to the noise (a speed threshold alone would not
    see a resting tool under 2 mm of noise: it reads as 0.05 m/s)."""
    path, truth = _write(tmp_path, "arrival", 6, seed=45, position_noise_m=0.002)
    res = preprocess([path], figures=False)
    _check(res.demos, truth, release_tol=0.05)

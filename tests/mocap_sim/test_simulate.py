"""Tests of the session simulator: physics of the flight, the human swing, the transport, the truth
file and the files it writes (read back through mimic.recording)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mimic.errors import ConfigError
from mimic.mocap_sim import (
    TOPICS,
    sim_config,
    simulate_flight,
    simulate_session,
    simulate_to_file,
    solve_release_velocity,
    truth_path,
)
from mimic.mocap_sim.session import GRIP_OFFSET
from mimic.physics import GRAVITY, Bottle

EFF, OBJ, NET = TOPICS["effector"], TOPICS["object"], TOPICS["net"]


@pytest.fixture(scope="module")
def compact():
    return simulate_session(
        sim_config(
            demos=12, seed=7, style="compact", aborted_fraction=1 / 6, occluded_fraction=1 / 6
        )
    )


@pytest.fixture(scope="module")
def wide():
    return simulate_session(sim_config(demos=8, seed=3, style="wide", dropout_rate=0.01))


def _thrown(session):
    return [d for d in session.truth["demos"] if d["release_time"] is not None]


# --- bottle physics ---------------------------------------------------------------------------


def test_flight_without_drag_is_the_parabola():
    model = Bottle(drag=False)
    p0, v0 = np.array([0.5, 0.2, 1.3]), np.array([-2.0, 0.3, 1.5])
    f = simulate_flight(p0, v0, model, plane_z=0.0, t0=10.0)
    t = np.linspace(0, f.crossing_time, 50)
    p, v = f.state(10.0 + t)
    expected = p0 + np.outer(t, v0) + np.outer(0.5 * t**2, [0, 0, -GRAVITY])
    assert np.abs(p - expected).max() < 1e-9
    assert np.abs(v - (v0 + np.outer(t, [0, 0, -GRAVITY]))).max() < 1e-9
    tc = (v0[2] + math.sqrt(v0[2] ** 2 + 2 * GRAVITY * p0[2])) / GRAVITY
    assert f.crossing_time == pytest.approx(tc, abs=1e-9)
    assert f.crossing[:2] == pytest.approx(p0[:2] + v0[:2] * tc, abs=1e-9)


def test_terminal_speed_of_an_empty_bottle():
    model = Bottle()
    assert 6.0 <= model.terminal_speed <= 10.0
    # dropped from 30 m it approaches (never exceeds) the terminal speed
    f = simulate_flight([0, 0, 30.0], [0, 0, 0.0], model)
    _, v = f.state(np.array([f.crossing_time]))
    assert 0.97 * model.terminal_speed < np.linalg.norm(v) < model.terminal_speed


@pytest.mark.parametrize("elev_deg", [15.0, 30.0, 45.0])
def test_release_velocity_hits_the_target(elev_deg):
    model = Bottle()
    p0, target = np.array([0.7, 0.3, 1.25]), np.array([-0.9, 0.6, 0.0])
    v = solve_release_velocity(p0, target, math.radians(elev_deg), model)
    assert math.degrees(math.atan2(v[2], np.hypot(v[0], v[1]))) == pytest.approx(elev_deg)
    f = simulate_flight(p0, v, model)
    assert np.linalg.norm(f.crossing - target) < 1e-3
    # drag matters: the drag-free parabola with this velocity overshoots by a lot
    free = simulate_flight(p0, v, Bottle(drag=False))
    assert np.linalg.norm(free.crossing[:2] - target[:2]) > 0.1


# --- truth and human swing --------------------------------------------------------------------


@pytest.mark.parametrize("which", ["compact", "wide"])
def test_targets_and_yaw_in_the_style_range(which, request):
    s = request.getfixturevalue(which)
    lo, hi, yaw = {"compact": (1.5, 1.8, 30), "wide": (1.6, 3.6, 90)}[which]
    for d in s.truth["demos"]:
        assert abs(d["start_yaw"]) <= math.radians(yaw)
        # the start yaw is the effector's orientation at motion start
        tr = s.true_tracks[EFF]
        i = np.searchsorted(tr.times, d["motion_start"]) - 1
        assert Rotation.from_quat(tr.orientations[i]).as_euler("ZYX")[0] == pytest.approx(
            d["start_yaw"], abs=1e-6
        )
    for d in _thrown(s):
        along = d["start_position"][0] - d["target"][0]
        assert lo - 1e-3 <= along <= hi + 1e-3
        assert d["target"][2] == s.truth["target_plane_z"]


def test_truth_target_is_the_drag_flight_crossing(compact):
    model = Bottle()
    for d in _thrown(compact):
        f = simulate_flight(d["release_position"], d["release_velocity"], model)
        assert np.linalg.norm(f.crossing - d["target"]) < 1e-6
        # the bottle passes the net's front edge, then is caught before reaching the plane
        assert d["release_time"] < d["net_passed_time"] < d["caught_time"]
        assert d["caught_time"] < d["release_time"] + f.crossing_time


def test_release_is_human_like(compact, wide):
    for s in (compact, wide):
        for d in _thrown(s):
            assert 2.5 <= np.linalg.norm(d["release_velocity"]) <= 6.5
            assert 1.0 <= d["release_position"][2] <= 1.6
            assert 0.6 <= d["release_time"] - d["motion_start"] <= 1.2
            assert 1.0 <= d["motion_start"] - d["rest_start"] <= 3.2


def test_bottle_follows_the_true_flight(compact):
    b = compact.true_tracks[OBJ]
    model = Bottle()
    for d in _thrown(compact):
        f = simulate_flight(d["release_position"], d["release_velocity"], model)
        m = (b.times >= d["release_time"]) & (b.times < d["caught_time"])
        p, _ = f.state(b.times[m] - d["release_time"])
        assert m.sum() > 20
        assert np.abs(b.positions[m] - p).max() < 1e-6


def test_rest_at_the_datum(compact):
    datum = np.array(compact.truth["datum_xy"])
    tol = np.array(compact.truth["datum_tolerance_xy"])
    for topic in (EFF, OBJ):
        tr = compact.tracks[topic]
        for d in compact.truth["demos"]:
            m = (tr.times > d["rest_start"]) & (tr.times < d["motion_start"])
            assert tr.times[m][-1] - tr.times[m][0] >= 1.0
            xy = tr.positions[m, :2]
            assert (np.abs(xy - datum) < tol).all()
            assert tr.positions[m].std(axis=0).max() < 0.0005  # only mocap noise
    # the effector leaves the datum box soon after motion start
    e = compact.tracks[EFF]
    for d in compact.truth["demos"]:
        m = (e.times > d["motion_start"]) & (e.times < d["motion_start"] + 0.5)
        assert (np.abs(e.positions[m, :2] - datum) > tol).any(axis=1).any()


def test_bottle_in_hand_until_release(compact):
    e, b = compact.true_tracks[EFF], compact.true_tracks[OBJ]
    dist = np.linalg.norm(e.positions - b.positions, axis=1)
    grip = np.linalg.norm(GRIP_OFFSET)
    for d in compact.truth["demos"]:
        before = (e.times >= d["rest_start"]) & (
            e.times < (d["release_time"] or d["motion_start"] + 2)
        )
        assert np.abs(dist[before] - grip).max() < 1e-9
        if d["release_time"] is None:
            continue
        after = (e.times > d["release_time"] + 0.25) & (e.times < d["release_time"] + 0.35)
        assert dist[after].min() > 0.2
        # bottle velocity at release = truth release velocity (finite differences)
        i = np.searchsorted(b.times, d["release_time"])
        v = (b.positions[i + 1] - b.positions[i]) / (b.times[i + 1] - b.times[i])
        assert np.linalg.norm(v - d["release_velocity"]) < 0.2


def test_aborted_and_occluded_demos(compact):
    kinds = [d["kind"] for d in compact.truth["demos"]]
    assert kinds.count("aborted") == 2 and kinds.count("flight_occluded") == 2
    b = compact.tracks[OBJ]
    for d in compact.truth["demos"]:
        assert d["aborted"] == (d["kind"] == "aborted")
        assert d["flight_occluded"] == (d["kind"] == "flight_occluded")
        if d["aborted"]:
            assert d["release_time"] is None and d["target"] is None
            assert d["net_passed_time"] is None
        elif d["flight_occluded"]:
            m = (b.times >= d["release_time"] - 0.001) & (b.times <= d["caught_time"])
            assert not m.any()
            # tracked again on the net right after
            m = (b.times > d["caught_time"]) & (b.times < d["caught_time"] + 0.2)
            assert m.sum() > 10
        else:
            m = (b.times >= d["release_time"]) & (b.times <= d["caught_time"])
            assert m.sum() > 20


def test_plain_parabola_misses_the_true_target(compact):
    """A drag-free fit to the free-fall samples misses by centimetres (why a drag fit exists)."""
    b = compact.tracks[OBJ]
    misses = []
    for d in _thrown(compact):
        if d["flight_occluded"]:
            continue
        m = (b.times > d["release_time"] + 0.02) & (b.times < d["caught_time"] - 0.01)
        t = b.times[m] - d["release_time"]
        p = b.positions[m]
        cz = np.polyfit(t, p[:, 2], 2)
        cz[-1] -= compact.truth["target_plane_z"]
        tc = max(np.roots(cz).real)
        hit = [np.polyval(np.polyfit(t, p[:, k], 1), tc) for k in (0, 1)]
        misses.append(np.hypot(*(np.array(hit) - d["target"][:2])))
    assert len(misses) >= 6
    assert np.median(misses) > 0.03


# --- transport --------------------------------------------------------------------------------


def test_transport_rate_noise_and_drops(wide):
    s, rate = wide, 120.0
    n_frames = len(s.frame_times)
    for topic, tr in s.tracks.items():
        dt = np.diff(tr.times)
        assert (dt > 0).all()
        assert np.median(dt) == pytest.approx(1 / rate, rel=0.01)
        assert len(tr) / (tr.times[-1] - tr.times[0]) == pytest.approx(rate * 0.99, rel=0.01)
        lost = n_frames - len(tr)
        assert 0.4 * 0.01 * n_frames < lost < 2.0 * 0.01 * n_frames
        rec = s.record_times[topic]
        assert (np.diff(rec) >= 0).all() and (rec > tr.times).all()
        assert np.median(rec - tr.times) == pytest.approx(0.004, abs=0.001)
        # stamp jitter around the exposure grid: a fraction of a millisecond
        jitter = tr.times - s.frame_times[s.frame_index[topic]]
        assert 0.0001 < jitter.std() < 0.0005
    net = s.tracks[NET]
    noise = net.positions - np.asarray(s.truth["net_position"])
    assert 0.0001 < noise.std() < 0.0005  # fraction of a millimetre
    # one frame's bodies arrive together (a burst) within 0.1 ms
    common = np.intersect1d(s.frame_index[EFF], s.frame_index[NET])
    i_e = np.searchsorted(s.frame_index[EFF], common)
    i_n = np.searchsorted(s.frame_index[NET], common)
    gap = s.record_times[NET][i_n] - s.record_times[EFF][i_e]
    assert (np.abs(gap) < 1e-4).all()


def test_occlusions_option():
    s = simulate_session(sim_config(demos=2, seed=1, dropout_rate=0.0, occlusions_per_min=30.0))
    gaps = [np.diff(tr.times).max() for tr in s.tracks.values()]
    assert max(gaps) > 0.05


def test_same_seed_same_bits_different_seed_differs():
    a = simulate_session(sim_config(demos=2, seed=11, aborted_fraction=0.5))
    b = simulate_session(sim_config(demos=2, seed=11, aborted_fraction=0.5))
    c = simulate_session(sim_config(demos=2, seed=12, aborted_fraction=0.5))
    assert a.truth == b.truth
    for topic in a.tracks:
        assert np.array_equal(a.tracks[topic].times, b.tracks[topic].times)
        assert np.array_equal(a.tracks[topic].positions, b.tracks[topic].positions)
        assert np.array_equal(a.tracks[topic].orientations, b.tracks[topic].orientations)
        assert np.array_equal(a.record_times[topic], b.record_times[topic])
    assert a.truth != c.truth
    assert not np.array_equal(a.tracks[EFF].positions[:100], c.tracks[EFF].positions[:100])


def test_bad_options_are_config_errors():
    with pytest.raises(ConfigError, match="style"):
        simulate_session(sim_config(demos=1, seed=0, style="sideways"))
    with pytest.raises(ConfigError, match="aborted_fraction"):
        simulate_session(sim_config(demos=1, seed=0, aborted_fraction=1.5))
    with pytest.raises(ConfigError, match="format"):
        simulate_to_file("/tmp/x.bag", 1, 0, fmt="hdf5")


# --- files ------------------------------------------------------------------------------------


def test_motive_csv_round_trip(tmp_path):
    from mimic.recording import read_recording

    out = tmp_path / "session.csv"
    truth = simulate_to_file(out, 2, seed=5, fmt="motive-csv", dropout_rate=0.01)
    session = simulate_session(sim_config(demos=2, seed=5, dropout_rate=0.01), epoch=0.0)
    on_disk = json.loads(truth_path(out).read_text())
    assert on_disk["demos"] == json.loads(json.dumps(truth["demos"]))
    assert on_disk["topics"] == {"effector": "TrashPickup", "object": "Bottle", "net": "CatchNet"}
    rec = read_recording(out)
    assert sorted(rec.names()) == ["Bottle", "CatchNet", "TrashPickup"]
    for tr in session.frame_grid_tracks():
        got = rec[tr.name]
        assert len(got) == len(session.frame_times)
        assert np.allclose(got.times, session.frame_times, atol=1e-6)
        assert np.array_equal(got.valid, tr.valid)
        assert np.allclose(got.positions[got.valid], tr.positions[tr.valid], atol=1e-6)
    assert on_disk["demos"][0]["motion_start"] < 4.0  # Motive's clock starts at the take


@pytest.mark.parametrize("fmt,name", [("ros1", "s.bag"), ("ros2", "s2"), ("ros2-mcap", "s.mcap")])
def test_bag_round_trip(tmp_path, fmt, name):
    pytest.importorskip("mimic.recording.rosbag_write")
    from mimic.recording import read_recording

    out = tmp_path / name
    truth = simulate_to_file(out, 2, seed=9, fmt=fmt, aborted_fraction=0.5)
    session = simulate_session(sim_config(demos=2, seed=9, aborted_fraction=0.5))
    assert truth_path(out).is_file()
    assert json.loads(truth_path(out).read_text())["demos"] == json.loads(
        json.dumps(truth["demos"])
    )
    rec = read_recording(out)
    assert sorted(rec.names()) == sorted(TOPICS.values())
    for topic, tr in session.tracks.items():
        got = rec[topic]
        assert len(got) == len(tr)
        assert np.abs(got.times - tr.times).max() < 1e-6  # realistic epoch, microsecond stamps
        assert np.abs(got.positions - tr.positions).max() < 1e-9


def test_cli_simulate(tmp_path):
    from typer.testing import CliRunner

    from mimic.cli import app

    out = tmp_path / "cli.csv"
    runner = CliRunner()
    res = runner.invoke(
        app, ["simulate", str(out), "--demos", "2", "--seed", "4", "--aborted", "0.5"]
    )
    assert res.exit_code == 0, res.output
    assert "motive-csv" in res.output and "1 aborted" in res.output
    assert out.is_file() and truth_path(out).is_file()
    res = runner.invoke(app, ["simulate", str(out), "--demos", "2"])
    assert res.exit_code == 1 and "already exists" in res.output

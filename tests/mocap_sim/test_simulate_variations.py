"""Tests of the session variations of the simulator (issue 10, point 7): per-throw drag, slide and
drop nets, arrival stamps and clock drift, camera rates, marker offsets, a rotated world, C3D and
Y-up Motive output, named families. Physics is checked against an independent integrator (our own
right-hand side in solve_ivp's LSODA, not the simulator's DOP853 flight) and closed forms."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mimic.errors import ConfigError
from mimic.mocap_sim import (
    FAMILIES,
    TOPICS,
    SessionGeometry,
    family_options,
    sim_config,
    simulate_session,
    simulate_to_file,
    truth_path,
)
from mimic.mocap_sim.session import GRIP_OFFSET

EFF, OBJ, NET = TOPICS["effector"], TOPICS["object"], TOPICS["net"]
G = 9.81


def _session_kwargs(name: str) -> dict:
    """The SimConfig keys of a session of family ``name`` (its settings resolved in
    simulate_session, the topics included)."""
    return {"family": name}


def _independent_crossing(p0, v0, k, plane_z, tumble=None):
    """Where a = -g e_z - k|v|v from (p0, v0) crosses z = plane_z (LSODA, our own RHS), and the
    dense solution. With a truth ``tumble`` (a tumbling bottle), k = k0 (1 - eps cos 2 theta),
    theta between the body z axis of R(t) = exp([omega t]) R0 and the velocity."""

    def rhs(t, y):
        v = y[3:]
        s = np.linalg.norm(v)
        kt = k
        if tumble is not None:
            r = Rotation.from_rotvec(np.asarray(tumble["omega"]) * t)
            axis = (r * Rotation.from_quat(tumble["release_orientation"])).apply([0.0, 0.0, 1.0])
            kt = k * (
                1 - tumble["drag_variation"] * math.cos(2 * math.acos(min(1, abs(axis @ v) / s)))
            )
        return np.concatenate([v, -kt * s * v - [0.0, 0.0, G]])

    def hit(_t, y):
        return y[2] - plane_z

    hit.terminal, hit.direction = True, -1
    sol = solve_ivp(
        rhs,
        (0, 10),
        np.concatenate([p0, v0]),
        method="LSODA",
        rtol=1e-11,
        atol=1e-12,
        events=hit,
        dense_output=True,
    )
    return sol.y_events[0][0][:3], sol.t_events[0][0], sol.sol


def _thrown(truth):
    return [d for d in truth["demos"] if d["release_time"] is not None]


@pytest.fixture(scope="module")
def arrival():
    return simulate_session(sim_config(demos=6, seed=21, **_session_kwargs("arrival")))


@pytest.fixture(scope="module")
def rotated():
    return simulate_session(sim_config(demos=5, seed=4, **_session_kwargs("rotated")))


# --- per-throw drag ---------------------------------------------------------------------------


def test_per_throw_drag_targets_are_exact():
    s = simulate_session(sim_config(demos=6, seed=2, drag_k=(0.05, 0.30)))
    ks = [d["drag_k"] for d in s.truth["demos"]]
    assert all(0.05 <= k <= 0.30 for k in ks) and len(set(ks)) == len(ks)
    assert s.truth["drag_k"] == [0.05, 0.30]
    b = s.true_tracks[OBJ]
    for d in _thrown(s.truth):
        hit, tc, sol = _independent_crossing(
            np.array(d["release_position"]), np.array(d["release_velocity"]), d["drag_k"], 0.0
        )
        assert np.linalg.norm(hit - d["target"]) < 1e-6
        assert tc == pytest.approx(d["flight_time_to_target"], abs=1e-6)
        # the published free flight is that flight
        m = (b.times >= d["release_time"]) & (b.times < d["caught_time"])
        assert np.abs(b.positions[m] - sol(b.times[m] - d["release_time"])[:3].T).max() < 1e-6
        # with another k the same release would miss by centimetres: k matters
        other, _, _ = _independent_crossing(
            np.array(d["release_position"]), np.array(d["release_velocity"]), 0.168, 0.0
        )
        if abs(d["drag_k"] - 0.168) > 0.05:
            assert np.linalg.norm(other - d["target"]) > 0.02
    one = simulate_session(sim_config(demos=2, seed=2, drag_k=0.12))
    assert [d["drag_k"] for d in one.truth["demos"]] == [0.12, 0.12]


# --- nets -------------------------------------------------------------------------------------


def test_slide_net_catches_before_the_plane_then_slides_at_constant_speed(arrival):
    truth = arrival.truth
    assert truth["net"]["kind"] == "slide" and truth["net"]["slope_deg"] == -20.0
    n = np.array(truth["net"]["normal"])
    down = np.array(truth["net"]["downhill"])
    edge = np.array(truth["net_position"])
    b = arrival.true_tracks[truth["topics"]["object"]]
    dt = np.diff(b.times)
    for d in _thrown(truth):
        assert 0.10 <= d["drag_k"] <= 0.16
        hit, tc, _ = _independent_crossing(
            np.array(d["release_position"]), np.array(d["release_velocity"]), d["drag_k"], 0.0
        )
        assert np.linalg.norm(hit - d["target"]) < 1e-6
        # caught on the net, above the plane, before the undisturbed flight reaches it
        assert d["caught_time"] < d["release_time"] + tc
        assert d["caught_position"][2] > truth["target_plane_z"] + 0.1
        # the bottle centre stays one radius off the net plane while it slides
        c0, c1 = d["caught_time"] + 0.15, d["caught_time"] + d["slide_time"]
        m = (b.times > c0) & (b.times < c1)
        assert m.sum() > 15
        gap = (b.positions[m] - edge) @ n
        assert np.abs(gap - 0.035).max() < 1e-9
        # roughly constant speed (0.8-2 m/s, a few % ripple), down the slope
        i = np.flatnonzero(m)[:-1]
        v = (b.positions[i + 1] - b.positions[i]) / dt[i][:, None]
        speed = np.linalg.norm(v, axis=1)
        assert 0.8 * 0.9 < speed.mean() < 2.0 * 1.1
        assert speed.mean() == pytest.approx(d["slide_speed"], rel=0.05)
        assert speed.std() / speed.mean() < 0.06
        assert (v @ down > 0.95 * speed).all() and (v[:, 2] < 0).all()
        assert 0.3 <= d["slide_time"] <= 1.0
        # then at rest where the truth says
        m = (b.times > d["settled_time"]) & (b.times < d["grasp_time"])
        assert np.abs(b.positions[m] - d["rest_position"]).max() < 1e-9


def test_short_slide_family_has_short_visible_flights():
    s = simulate_session(sim_config(demos=5, seed=8, **_session_kwargs("short-slide")))
    for d in _thrown(s.truth):
        assert 0.15 <= d["caught_time"] - d["release_time"] <= 0.3
        hit, _, _ = _independent_crossing(
            np.array(d["release_position"]), np.array(d["release_velocity"]), d["drag_k"], 0.0
        )
        assert np.linalg.norm(hit - d["target"]) < 1e-6
        assert d["rest_position"][2] < d["caught_position"][2] - 0.2  # slid down the backstop


def test_drop_net_falls_with_a_non_ballistic_deceleration(rotated):
    truth = rotated.truth
    assert truth["net"]["kind"] == "drop"
    b = rotated.true_tracks[truth["topics"]["object"]]
    for d in _thrown(truth):
        m = (b.times > d["caught_time"]) & (b.times < d["settled_time"])
        z = b.positions[m, 2]
        depth = d["caught_position"][2] - z.min()
        assert 0.05 < depth < 0.4  # the marker offset (1 cm) moves the pivot a little
        acc = np.diff(z, 2) / np.diff(b.times[m])[:-1] ** 2
        assert acc.min() > -0.75 * G  # braked: never free fall
        assert d["rest_position"][2] == pytest.approx(d["caught_position"][2] - depth, abs=0.02)


# --- stamps, rates ----------------------------------------------------------------------------


def test_arrival_stamps_come_in_bursts_on_another_clock(arrival):
    truth = arrival.truth
    assert truth["stamp_clock"] == "arrival"
    stamps = []
    for topic, tr in arrival.tracks.items():
        assert np.array_equal(tr.times, arrival.record_times[topic])
        assert (np.diff(tr.times) > 0).all()
        stamps.append(tr.times)
        # the recorder's clock runs behind the capture: latency ~4 ms, never negative
        lag = tr.times - arrival.frame_times[arrival.frame_index[topic]]
        assert np.median(lag) == pytest.approx(0.004, abs=0.001) and lag.min() > 0
        # frames queued in a stall reach the recorder within a millisecond of each other
        assert (np.diff(tr.times) < 0.001).sum() >= 3
    gaps = np.diff(np.sort(np.concatenate(stamps)))
    assert (gaps > 1.9e-5).all()  # sequential messages, 20 us apart at least
    assert np.mean(gaps < 1e-4) > 0.6  # mostly bursts: the bodies of a frame
    # the truth stays on the capture clock: release times fall between stamps, off by ~4 ms
    kw = {**_session_kwargs("arrival"), "stamp_clock": "exposure"}
    exposure = simulate_session(sim_config(demos=6, seed=21, **kw))
    assert exposure.truth["demos"] == truth["demos"]
    for topic in arrival.tracks:
        assert np.array_equal(exposure.tracks[topic].positions, arrival.tracks[topic].positions)
        d = arrival.tracks[topic].times - exposure.tracks[topic].times
        assert 0.002 < np.median(d) < 0.006


def test_clock_drift():
    s = simulate_session(sim_config(demos=2, seed=3, camera_rate_hz=360.0, clock_drift_ppm=50.0))
    assert s.truth["camera_rate_true_hz"] == pytest.approx(360.0 * (1 + 50e-6))
    # (stamps near the 1.7e9 s epoch: float resolution ~0.2 us)
    assert np.diff(s.frame_times).mean() == pytest.approx(1 / (360.0 * (1 + 50e-6)), rel=1e-7)
    assert np.diff(s.frame_stamps).mean() == pytest.approx(1 / 360.0, rel=1e-7)
    e = s.tracks[EFF]
    cam = s.frame_stamps[s.frame_index[EFF]]
    assert np.abs(e.times - cam).max() < 0.002  # exposure stamps on the camera's clock
    drift = s.frame_stamps[-1] - s.frame_times[-1]
    assert drift == pytest.approx(50e-6 * (s.frame_times[-1] - s.frame_times[0]), abs=1e-6)


@pytest.mark.parametrize("rate", [60.0, 360.0])
def test_camera_rates(rate):
    s = simulate_session(sim_config(demos=3, seed=6, camera_rate_hz=rate, drag_k=(0.05, 0.3)))
    for tr in s.tracks.values():
        assert np.median(np.diff(tr.times)) == pytest.approx(1 / rate, rel=0.02)
    b = s.tracks[OBJ]
    for d in _thrown(s.truth):
        hit, _, _ = _independent_crossing(
            np.array(d["release_position"]), np.array(d["release_velocity"]), d["drag_k"], 0.0
        )
        assert np.linalg.norm(hit - d["target"]) < 1e-6
        m = (b.times >= d["release_time"]) & (b.times < d["caught_time"])
        flight = d["caught_time"] - d["release_time"]
        assert m.sum() >= int(0.9 * flight * rate) - 2


# --- marker offsets and the rotated world -----------------------------------------------------


def test_marker_offsets_move_the_pivots_not_the_truth():
    s = simulate_session(sim_config(demos=3, seed=5, marker_offset_m=0.02, drag_k=0.15))
    off = {k: np.array(v) for k, v in s.truth["marker_offsets"].items()}
    assert np.linalg.norm(off["effector"]) == pytest.approx(0.02)
    assert np.linalg.norm(off["object"]) == pytest.approx(0.02)
    e, b = s.true_tracks[EFF], s.true_tracks[OBJ]
    re, rb = Rotation.from_quat(e.orientations), Rotation.from_quat(b.orientations)
    centre = b.positions - rb.apply(off["object"])
    nominal = e.positions - re.apply(off["effector"])
    for d in _thrown(s.truth):
        # in the hand: bottle centre = grip point of the nominal tool point
        m = (e.times > d["motion_start"]) & (e.times < d["release_time"])
        grip = nominal[m] + re[m].apply(GRIP_OFFSET)
        assert np.abs(centre[m] - grip).max() < 1e-9
        assert np.abs(b.positions[m] - grip).max() > 0.005  # the pivot is elsewhere
        # in flight: the centre follows the drag flight whose crossing is the target
        _, _, sol = _independent_crossing(
            np.array(d["release_position"]), np.array(d["release_velocity"]), 0.15, 0.0
        )
        m = (b.times >= d["release_time"]) & (b.times < d["caught_time"])
        assert np.abs(centre[m] - sol(b.times[m] - d["release_time"])[:3].T).max() < 1e-6


def test_rotated_world_truth_matches_the_published_poses(rotated):
    truth = rotated.truth
    assert truth["throw_axis"] == "+y" and truth["datum_xy"] == pytest.approx([-1.2, 2.0])
    topics = truth["topics"]
    e, b, net = (rotated.true_tracks[topics[k]] for k in ("effector", "object", "net"))
    assert np.abs(net.positions - truth["net_position"]).max() < 1e-12
    off = {k: np.array(v) for k, v in truth["marker_offsets"].items()}
    centre = b.positions - Rotation.from_quat(b.orientations).apply(off["object"])
    nominal = e.positions - Rotation.from_quat(e.orientations).apply(off["effector"])
    datum, tol = np.array(truth["datum_xy"]), np.array(truth["datum_tolerance_xy"])
    for d in truth["demos"]:
        m = (e.times > d["rest_start"] + 0.05) & (e.times < d["motion_start"])
        assert (np.abs(nominal[m, :2] - datum) < tol).all()
        i = np.searchsorted(e.times, d["motion_start"]) - 1
        assert nominal[i] == pytest.approx(d["start_position"], abs=1e-6)
        yaw = Rotation.from_quat(e.orientations[i]).as_euler("ZYX")[0]
        assert math.remainder(yaw - d["start_yaw"], 2 * math.pi) == pytest.approx(0, abs=1e-6)
        if d["release_time"] is None:
            continue
        rel = np.array(d["target"]) - d["start_position"]
        assert rel[1] > 1.0 and abs(rel[0]) < 0.7  # thrown along +y
        hit, _, sol = _independent_crossing(
            np.array(d["release_position"]), np.array(d["release_velocity"]), d["drag_k"], 0.0
        )
        assert np.linalg.norm(hit - d["target"]) < 1e-6
        m = (b.times >= d["release_time"]) & (b.times < d["caught_time"])
        assert np.abs(centre[m] - sol(b.times[m] - d["release_time"])[:3].T).max() < 1e-6
        j = np.searchsorted(e.times, d["release_time"])
        ahead = e.times[j] - d["release_time"]  # < 1/60 s
        expected = np.array(d["effector_release_position"])
        expected += ahead * np.array(d["effector_release_velocity"])
        assert np.linalg.norm(nominal[j] - expected) < 0.01
    # noise of 1 mm on the published samples
    noise = rotated.tracks[topics["net"]].positions - truth["net_position"]
    assert noise.std() == pytest.approx(0.001, rel=0.15)


# --- files ------------------------------------------------------------------------------------


def test_c3d_round_trip(tmp_path):
    from mimic.recording import read_recording

    out = tmp_path / "take.c3d"
    kw = dict(dropout_rate=0.01, marker_offset_m=0.01, net="slide", camera_rate_hz=240.0)
    truth = simulate_to_file(out, 2, seed=13, fmt="c3d", **kw)
    assert truth["recording"]["stamps"] == "camera frame grid"
    session = simulate_session(sim_config(demos=2, seed=13, **kw), epoch=0.0)
    assert json.loads(truth_path(out).read_text())["recording"]["format"] == "c3d"
    rec = read_recording(out)
    assert sorted(rec.names()) == ["Bottle", "CatchNet", "TrashPickup"]
    for tr in session.frame_grid_tracks():
        got = rec[tr.name]
        assert np.allclose(got.times, session.frame_times, atol=1e-9)
        assert np.array_equal(got.valid, tr.valid)
        # the C3D body's position is its marker centroid = the published pivot
        ok = tr.valid
        assert np.abs(got.positions[ok] - tr.positions[ok]).max() < 2e-6  # float32 mm
        # orientation relative to the first fully visible frame
        ref = np.flatnonzero(ok)[0]
        expected = (
            Rotation.from_quat(tr.orientations[ok]) * Rotation.from_quat(tr.orientations[ref]).inv()
        )
        ang = (Rotation.from_quat(got.orientations[ok]) * expected.inv()).magnitude()
        assert ang.max() < 1e-4


def test_y_up_motive_round_trip(tmp_path):
    from mimic.recording import read_recording

    out = tmp_path / "yup.csv"
    truth = simulate_to_file(out, 2, seed=5, fmt="motive-csv", y_up=True, net="drop")
    assert truth["recording"]["y_up"] is True
    session = simulate_session(sim_config(demos=2, seed=5, net="drop"), epoch=0.0)
    z_up = read_recording(out, z_up=True)
    raw = read_recording(out)
    for tr in session.frame_grid_tracks():
        got = z_up[tr.name]
        ok = tr.valid
        assert np.array_equal(got.valid, ok)
        assert np.abs(got.positions[ok] - tr.positions[ok]).max() < 2e-6
        ang = (
            Rotation.from_quat(got.orientations[ok]) * Rotation.from_quat(tr.orientations[ok]).inv()
        ).magnitude()
        assert ang.max() < 1e-5
        # as written, the height is Motive's Y and z_up's -y is Motive's Z
        assert np.abs(raw[tr.name].positions[ok, 1] - tr.positions[ok, 2]).max() < 2e-6
        assert np.abs(raw[tr.name].positions[ok, 2] + tr.positions[ok, 1]).max() < 2e-6


@pytest.mark.parametrize("name", ["arrival", "fast"])
def test_pose_stamped_family_bag(tmp_path, name):
    pytest.importorskip("mimic.recording.rosbag_write")
    from mimic.recording import read_recording

    out = tmp_path / "s.bag"
    truth = simulate_to_file(out, 2, seed=1, **family_options(name))
    assert truth["recording"]["msgtype"] == "geometry_msgs/msg/PoseStamped"
    assert truth["recording"]["stamps"] == "arrival"
    rec = read_recording(out)
    assert sorted(rec.names()) == sorted(truth["topics"].values())
    session = simulate_session(sim_config(demos=2, seed=1, **_session_kwargs(name)))
    for topic, tr in session.tracks.items():
        got = rec[topic]
        assert np.abs(got.times - tr.times).max() < 1e-6
        assert np.abs(got.positions - tr.positions).max() < 1e-9


# --- families, seeds, options, CLI ------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_families_are_physically_valid(name):
    s = simulate_session(sim_config(demos=3, seed=17, **_session_kwargs(name)))
    for d in _thrown(s.truth):
        k = d["drag_k"]
        hit, tc, _ = _independent_crossing(
            np.array(d["release_position"]), np.array(d["release_velocity"]), k, 0.0, d["tumble"]
        )
        assert np.linalg.norm(hit - d["target"]) < 1e-6
        assert d["release_time"] < d["caught_time"] < d["release_time"] + tc
        assert 2.5 <= np.linalg.norm(d["release_velocity"]) <= 6.5
    family_options(name)["fmt"] = "changed"  # a copy
    assert FAMILIES[name]["fmt"] != "changed"


def test_variations_same_seed_same_bits():
    kw = dict(
        drag_k=(0.05, 0.3),
        net="slide",
        stamp_clock="arrival",
        clock_drift_ppm=20.0,
        marker_offset_m=0.01,
        geometry=SessionGeometry(throw_axis="-y", world_datum_xy=(3.0, -1.0)),
    )
    a, b = (
        simulate_session(sim_config(demos=2, seed=9, **kw)),
        simulate_session(sim_config(demos=2, seed=9, **kw)),
    )
    assert a.truth == b.truth
    for topic in a.tracks:
        assert np.array_equal(a.tracks[topic].times, b.tracks[topic].times)
        assert np.array_equal(a.tracks[topic].positions, b.tracks[topic].positions)
        assert np.array_equal(a.record_times[topic], b.record_times[topic])
    assert a.truth["throw_axis"] == "-y"


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(drag_k=(0.01, 0.2)), "drag_k"),
        (dict(drag_k=1.5), "drag_k"),
        (dict(net="hammock"), "net"),
        (dict(stamp_clock="gps"), "stamp_clock"),
        (dict(geometry=SessionGeometry(throw_axis="+z")), "throw_axis"),
        (dict(marker_offset_m=-0.01), "marker_offset"),
        (dict(camera_rate_hz=0.0), "camera_rate"),
    ],
)
def test_bad_variation_options(kw, match):
    with pytest.raises(ConfigError, match=match):
        simulate_session(sim_config(demos=1, seed=0, **kw))
    with pytest.raises(ConfigError, match="family"):
        family_options("nope")


def test_cli_family_with_override(tmp_path):
    from typer.testing import CliRunner

    from mimic.cli import app

    out = tmp_path / "fam.bag"
    res = CliRunner().invoke(
        app,
        ["simulate", str(out), "-n", "2", "--family", "arrival", "--camera-rate", "240"],
    )
    assert res.exit_code == 0, res.output
    truth = json.loads(truth_path(out).read_text())
    assert truth["camera_rate_hz"] == 240.0 and truth["stamp_clock"] == "arrival"
    assert truth["net"]["kind"] == "slide"
    assert truth["recording"]["msgtype"] == "geometry_msgs/msg/PoseStamped"
    out2 = tmp_path / "rot.csv"
    res = CliRunner().invoke(
        app,
        [
            "simulate", str(out2), "-n", "1", "--throw-axis", "+x", "--datum", "2,1",
            "--drag-k", "0.1:0.2", "--net", "drop", "--y-up",
        ],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    truth = json.loads(truth_path(out2).read_text())
    assert truth["throw_axis"] == "+x" and truth["datum_xy"] == [2.0, 1.0]
    assert 0.1 <= truth["demos"][0]["drag_k"] <= 0.2 and truth["recording"]["y_up"]

"""The paper-like and tumbling session families of ``mimic simulate`` (issue 19).

``paper`` reproduces the authors' published session as PAPER.md's last section measures it (a
bursty driver forward-filled onto a 100 Hz grid, pre-cut 1.5 s windows, short visible flights,
per-throw k like the fits); ``tumbling`` a bottle that spins, whose drag depends on its attitude
and whose tracked pivot is off its centre of mass. Everything is checked on a written ROS 1 bag
read back through ``mimic.recording.read_recording``, and the physics against our own integrator
(LSODA on our own right-hand side with SciPy rotations, not the simulator's code)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mimic.errors import ConfigError
from mimic.mocap_sim import (
    TOPICS,
    family_options,
    sim_config,
    simulate_session,
    simulate_to_file,
    truth_path,
)
from mimic.recording import read_recording

pytest.importorskip("mimic.recording.rosbag_write")

EFF, OBJ, NET = TOPICS["effector"], TOPICS["object"], TOPICS["net"]
G = 9.81
N_PAPER = 52


def _session_kwargs(name: str) -> dict:
    """The config keys of a session of family ``name``: simulate_session resolves its settings
    (its topics included)."""
    return {"family": name}


def _com_flight(d: dict, plane_z: float = 0.0):
    """Our own integration of the centre of mass from the truth's release state, with the truth's
    tumble (k0 (1 - eps cos 2 theta)) when there is one: (crossing point, crossing time, dense
    solution on the time since release)."""
    k0 = d["drag_k"]
    tum = d["tumble"]

    def rhs(t, y):
        v = y[3:]
        s = float(np.linalg.norm(v))
        k = k0
        if tum is not None:
            r = Rotation.from_rotvec(np.asarray(tum["omega"]) * t) * Rotation.from_quat(
                tum["release_orientation"]
            )
            theta = math.acos(float(np.clip(r.apply([0.0, 0.0, 1.0]) @ v / s, -1.0, 1.0)))
            k = k0 * (1.0 - tum["drag_variation"] * math.cos(2.0 * theta))
        return np.concatenate([v, -k * s * v - [0.0, 0.0, G]])

    def hit(_t, y):
        return y[2] - plane_z

    hit.terminal, hit.direction = True, -1
    sol = solve_ivp(
        rhs,
        (0.0, 10.0),
        np.concatenate([d["release_position"], d["release_velocity"]]),
        method="LSODA",
        rtol=1e-11,
        atol=1e-12,
        events=hit,
        dense_output=True,
    )
    return sol.y_events[0][0][:3], float(sol.t_events[0][0]), sol.sol


# --- the paper family -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "paper.bag"
    truth = simulate_to_file(out, N_PAPER, seed=7, **family_options("paper"))
    return truth, read_recording(out)


def _windows(times: np.ndarray) -> list[np.ndarray]:
    """Sample indices of each run of stamps without a gap."""
    cut = np.nonzero(np.diff(times) > 0.1)[0] + 1
    return np.split(np.arange(len(times)), cut)


def test_paper_bag_is_odometry_on_the_default_topics(paper):
    truth, rec = paper
    assert sorted(rec.names()) == sorted(TOPICS.values())
    assert all(rec[t].msgtype.endswith("Odometry") for t in TOPICS.values())
    assert truth["recording"]["stamps"] == "forward-filled 100 Hz grid"
    # z up, throws along -x and a little -y (the target relative to the tool's start)
    rows = [d for d in truth["demos"] if d["target"] is not None]
    rel = np.array([np.subtract(d["target"], d["start_position"]) for d in rows])
    assert (rel[:, 0] < -1.0).all() and rel[:, 1].mean() < -0.03
    assert truth["throw_axis"] == "-x" and truth["target_plane_z"] == 0.0


def test_paper_grid_forward_filled_with_bit_identical_repeats(paper):
    _, rec = paper
    for topic in TOPICS.values():
        tr = rec[topic]
        # every stamp on the 100 Hz grid (the session's epoch is a whole second)
        steps = (tr.times - tr.times[0]) * 100.0
        assert np.abs(steps - np.round(steps)).max() < 1e-4
        pose = np.hstack([tr.positions, tr.orientations])
        changed, seconds, intervals = 0, 0.0, []
        for w in _windows(tr.times):
            assert np.allclose(np.diff(tr.times[w]), 0.01, atol=1e-6)
            p = pose[w]
            same = p[1:] == p[:-1]
            # a repeat repeats the whole pose, bit for bit; otherwise the pose has moved
            assert (same.all(axis=1) | ~same.any(axis=1)).all()
            new = np.nonzero(~same.all(axis=1))[0]
            changed += len(new)
            seconds += 0.01 * (len(w) - 1)
            intervals += list(np.diff(tr.times[w][new + 1]))
        rate = changed / seconds
        assert 20.0 <= rate <= 32.0, (topic, rate)
        iv = np.array(intervals)
        assert np.median(iv) == pytest.approx(0.04, abs=0.006)
        assert np.percentile(iv, 2) >= 0.0099 and np.percentile(iv, 98) <= 0.0601


def test_paper_pre_cut_windows_with_gaps(paper):
    truth, rec = paper
    tr = rec[OBJ]
    wins = _windows(tr.times)
    assert len(wins) == N_PAPER
    starts = np.array([tr.times[w[0]] for w in wins])
    for w in wins:
        assert tr.times[w[-1]] - tr.times[w[0]] == pytest.approx(1.49, abs=1e-6)
    assert np.diff(starts).min() > 3.0  # gaps: nothing between windows
    for d, s in zip(truth["demos"], starts, strict=True):
        assert d["window_start"] == pytest.approx(s, abs=1e-6)
        assert d["window_end"] - d["window_start"] == pytest.approx(1.5)
        lead = d["motion_start"] - d["window_start"]
        assert -1e-6 <= lead <= 0.4 + 1e-6
    leads = [d["motion_start"] - d["window_start"] for d in truth["demos"]]
    assert np.ptp(leads) > 0.2  # drawn, not one constant


def test_paper_bottle_in_the_gripper_is_0_2_m_from_the_tool(paper):
    truth, rec = paper
    b, e = rec[OBJ], rec[EFF]
    assert np.array_equal(b.times, e.times)
    for d in truth["demos"]:
        if d["release_time"] is None:
            continue
        m = (b.times >= d["window_start"]) & (b.times < d["release_time"])
        dist = np.linalg.norm(b.positions[m] - e.positions[m], axis=1)
        # (a body's lost frame shows its previous pose: off while the hand moves fast)
        assert m.sum() > 20 and np.percentile(np.abs(dist - 0.20), 90) < 0.002


def test_paper_short_visible_flights_and_valid_throws(paper):
    truth, rec = paper
    b = rec[OBJ]
    valid = [d for d in truth["demos"] if d["valid"]]
    kinds = [d["kind"] for d in truth["demos"]]
    assert len(valid) == kinds.count("ok") and 40 <= len(valid) <= 50
    flights = np.array([d["caught_time"] - d["release_time"] for d in valid])
    assert flights.min() >= 0.09 and flights.max() <= 0.35
    assert 0.22 <= np.median(flights) <= 0.32
    distinct = []
    for d in valid:
        # the whole visible flight is inside the window, and ballistic on the recording
        assert d["window_start"] < d["release_time"] < d["caught_time"] < d["window_end"]
        m = (b.times >= d["release_time"]) & (b.times <= d["caught_time"])
        p = b.positions[m]
        new = np.r_[True, np.any(p[1:] != p[:-1], axis=1)]
        distinct.append(int(new.sum()))
        # the recorded flight lies on the truth's drag flight, up to the forward-fill delay (a
        # sample shows a frame up to a burst interval + latency + a grid step old: 64 ms)
        _, _, sol = _com_flight(d)
        late = b.times[m][new] > d["release_time"] + 0.065
        for tt, q in zip(b.times[m][new][late], p[new][late], strict=True):
            path = sol(np.linspace(0, tt - d["release_time"], 200))[:3].T
            gap = np.linalg.norm(path - q, axis=1)
            assert gap.min() < 0.003 and np.argmin(gap) > 0
    assert 5 <= np.median(distinct) <= 11  # the paper: a median of 8 distinct flight samples


def test_paper_per_throw_drag_is_one_bottles(paper):
    truth, _ = paper
    k = np.array([d["drag_k"] for d in truth["demos"] if d["release_time"] is not None])
    q1, med, q3 = np.percentile(k, [25, 50, 75])
    # one bottle: the session's k 0.30 +- 0.02 (PAPER.md); the per-throw fits' IQR 0.15-0.54
    # is mostly their own standard error (~0.16 a throw), so the true spread is small
    assert 0.24 <= q1 <= 0.30 and 0.27 <= med <= 0.33 and 0.30 <= q3 <= 0.37
    assert k.min() >= 0.15 and k.max() <= 0.5
    assert truth["drag_k"] == [0.27, 0.33]
    for d in truth["demos"]:
        if d["target"] is not None:
            hit, _, _ = _com_flight(d)
            assert np.linalg.norm(hit - d["target"]) < 1e-6


def test_paper_same_seed_same_bits():
    kw = _session_kwargs("paper")
    a, b = (
        simulate_session(sim_config(demos=3, seed=3, **kw)),
        simulate_session(sim_config(demos=3, seed=3, **kw)),
    )
    assert a.truth == b.truth
    for topic in a.tracks:
        assert np.array_equal(a.tracks[topic].positions, b.tracks[topic].positions)
        assert np.array_equal(a.tracks[topic].times, b.tracks[topic].times)


def test_forward_fill_without_bursts_and_windows_on_any_family():
    # without bursts every frame is delivered, so at 120 Hz a 100 Hz grid changes nearly always
    s = simulate_session(sim_config(demos=2, seed=1, forward_fill_hz=100.0, window_s=2.0))
    tr = s.tracks[EFF]
    wins = _windows(tr.times)
    assert len(wins) == 2 and all(len(w) == 200 for w in wins)
    p = tr.positions[wins[0]]
    assert np.mean(np.any(p[1:] != p[:-1], axis=1)) > 0.95
    # windows alone keep the camera stream (120 Hz) inside the windows
    s = simulate_session(sim_config(demos=2, seed=1, window_s=2.0))
    wins = _windows(s.tracks[EFF].times)
    assert len(wins) == 2 and abs(np.median(np.diff(s.tracks[EFF].times)) - 1 / 120) < 1e-4


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(burst_interval_s=(0.01, 0.05)), "forward_fill_hz"),
        (dict(forward_fill_hz=5.0), "forward_fill_hz"),
        (dict(window_s=0.1), "window_s"),
        (dict(window_s=1.5, window_lead_s=(0.5, 0.2)), "window_lead_s"),
        (dict(drag_k=(0.1, 0.3), drag_k_distribution="gamma"), "drag_k_distribution"),
        (dict(grip_distance_m=1.0), "grip_distance_m"),
        (dict(tumbling=True, tumble_com_offset_m=(0.05, 0.02)), "tumble_com_offset_m"),
    ],
)
def test_bad_regime_options(kw, match):
    with pytest.raises(ConfigError, match=match):
        simulate_session(sim_config(demos=1, seed=0, **kw))


def test_forward_fill_needs_a_bag(tmp_path):
    with pytest.raises(ConfigError, match="forward_fill_hz"):
        simulate_to_file(tmp_path / "p.csv", 1, 0, fmt="motive-csv", forward_fill_hz=100.0)


# --- the tumbling bottle ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def tumbling(tmp_path_factory):
    out = tmp_path_factory.mktemp("tumbling") / "tumbling.bag"
    truth = simulate_to_file(out, 4, seed=11, **family_options("tumbling"))
    return truth, read_recording(out)


def _flight_samples(track, d, margin=0.005):
    m = (track.times > d["release_time"] + margin) & (track.times < d["caught_time"] - margin)
    return track.times[m], track.positions[m], track.orientations[m]


def test_tumbling_truth_records_offset_and_spin(tumbling):
    truth, _ = tumbling
    o = np.array(truth["tumble"]["com_offset"])
    assert 0.02 <= np.linalg.norm(o) <= 0.04
    assert truth["marker_offsets"]["object"] == pytest.approx(list(o))
    for d in truth["demos"]:
        t = d["tumble"]
        assert 1.0 <= t["spin_rev_s"] <= 3.0
        assert np.linalg.norm(t["omega"]) == pytest.approx(2 * math.pi * t["spin_rev_s"])
        assert 0.3 <= t["drag_variation"] <= 0.5


def test_tumbling_com_flight_ends_at_the_target(tumbling):
    truth, _ = tumbling
    misses_constant_k = []
    for d in truth["demos"]:
        hit, tc, _ = _com_flight(d)
        assert np.linalg.norm(hit - d["target"]) < 1e-6
        assert tc == pytest.approx(d["flight_time_to_target"], abs=1e-6)
        plain, _, _ = _com_flight({**d, "tumble": None})
        misses_constant_k.append(np.linalg.norm(plain - d["target"]))
    # the attitude-dependent drag matters: one k for the flight would land elsewhere
    assert max(misses_constant_k) > 0.01


def test_tumbling_tracked_pivot_is_off_the_com_by_o(tumbling):
    truth, rec = tumbling
    o = np.array(truth["tumble"]["com_offset"])
    b = rec[OBJ]
    for d in truth["demos"]:
        t, p, q = _flight_samples(b, d)
        assert len(t) > 20
        _, _, sol = _com_flight(d)
        com = sol(t - d["release_time"])[:3].T
        off = p - com
        # |tracked - com| = |o| (stamp jitter 0.2 ms, noise 0.2 mm)
        assert np.abs(np.linalg.norm(off, axis=1) - np.linalg.norm(o)).max() < 0.003
        # tracked = com + R o with R the orientation the mocap reports
        assert np.abs(off - Rotation.from_quat(q).apply(o)).max() < 0.003
        # so the pivot's flight is not the com's: it wobbles about it by 2-4 cm
        assert np.linalg.norm(off, axis=1).min() > 0.015


def test_tumbling_spin_as_recorded(tumbling):
    truth, rec = tumbling
    b = rec[OBJ]
    for d in truth["demos"]:
        t, _, q = _flight_samples(b, d)
        r = Rotation.from_quat(q)
        w = (r[1:] * r[:-1].inv()).as_rotvec() / np.diff(t)[:, None]
        assert np.median(np.linalg.norm(w, axis=1)) == pytest.approx(
            2 * math.pi * d["tumble"]["spin_rev_s"], rel=0.05
        )
        assert np.median(w, axis=0) == pytest.approx(d["tumble"]["omega"], abs=0.5)


def test_tumbling_option_on_another_family():
    kw = _session_kwargs("arrival") | {"tumbling": True}
    s = simulate_session(sim_config(demos=2, seed=5, **kw))
    assert s.truth["tumble"] is not None
    for d in s.truth["demos"]:
        hit, _, _ = _com_flight(d)
        assert np.linalg.norm(hit - d["target"]) < 1e-6
        assert d["release_time"] < d["caught_time"]


def test_cli_paper_and_tumbling(tmp_path):
    from typer.testing import CliRunner

    from mimic.cli import app

    out = tmp_path / "p.bag"
    res = CliRunner().invoke(app, ["simulate", str(out), "-n", "3", "--family", "paper"])
    assert res.exit_code == 0, res.output
    assert "forward-filled 100 Hz grid" in res.output and "3 windows of 1.5 s" in res.output
    truth = json.loads(truth_path(out).read_text())
    assert truth["delivery"]["forward_fill_hz"] == 100.0 and truth["tumble"] is None
    out = tmp_path / "t.bag"
    res = CliRunner().invoke(
        app,
        ["simulate", str(out), "-n", "1", "--tumbling", "--window", "2", "--forward-fill", "50"],
    )
    assert res.exit_code == 0, res.output
    truth = json.loads(truth_path(out).read_text())
    assert truth["tumble"]["com_offset_m"] >= 0.02 and truth["delivery"]["window_s"] == 2.0
    times = read_recording(out)[OBJ].times
    assert np.allclose(np.diff(times), 0.02, atol=1e-6) and len(times) == 100

"""Unit tests of the pre-processing steps on synthetic signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mimic.config import load_toml_model
from mimic.errors import ConfigError
from mimic.preprocess.assemble import assemble_features, split_train_val
from mimic.preprocess.config import SessionConfig, load_session_config
from mimic.preprocess.resample import clean_track, resample_track
from mimic.preprocess.signals import rolling_mean, windowed_derivative
from mimic.preprocess.split import split_at_datum
from mimic.preprocess.target import TargetError, fit_drag, fit_parabola
from mimic.quaternions import continuous_hemisphere
from mimic.recording.model import BodyTrack

ISSUE_TOML = """
[bodies]                     # bag topic, or rigid-body name in a Motive CSV
effector = "/vrpn_client_node/Gripper/pose"
object   = "/vrpn_client_node/Bottle/pose"
net      = "/vrpn_client_node/Net/pose"

[resample]
rate_hz = 100

[split]
datum_xy     = [0.94, 0.32]  # floor mark where the tool rests before each demonstration (m, world frame)
tolerance_xy_m = [0.05, 0.05]  # half-widths of the datum box (m)
dwell_s      = 1.0           # rest inside the box that marks a demonstration start

[events]
throw_axis = "-x"            # direction of throws; the net is passed when the object crosses it

[target]
plane_z = 0.0                # height of the plane the target lies in (m)
"""  # noqa: E501


def test_issue_config_is_accepted_and_typos_are_errors(tmp_path):
    f = tmp_path / "session.toml"
    f.write_text(ISSUE_TOML)
    cfg = load_session_config(f)
    assert cfg.bodies.effector == "/vrpn_client_node/Gripper/pose"
    assert cfg.resample.rate_hz == 100 and cfg.split.datum_xy == (0.94, 0.32)
    assert cfg.target.plane_z == 0.0 and cfg.events.throw_axis == "-x"
    assert cfg.target.method == "drag"  # default
    d = SessionConfig().model_dump()
    assert d["bodies"]["effector"] == "/mocap_node/TrashPickup/Odom"
    assert d["split"]["dwell_s"] == 1.0 and d["target"]["plane_z"] == 0.0
    f.write_text(ISSUE_TOML.replace("plane_z", "plane_zz"))
    with pytest.raises(ConfigError, match="plane_zz"):
        load_session_config(f)
    f.write_text('[events]\nthrow_axis = "z"\n')
    with pytest.raises(ConfigError, match="throw_axis"):
        load_toml_model(f, SessionConfig)


def _track(t, p, q=None, name="b"):
    q = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1)) if q is None else q
    return BodyTrack(name=name, times=t, positions=p, orientations=q)


def test_clean_track_sorts_dedupes_and_drops_zero_poses():
    t = np.array([0.0, 0.02, 0.01, 0.03, 0.03, 0.04])
    p = np.array([[1, 0, 0], [3, 0, 0], [2, 0, 0], [9, 9, 9], [4, 0, 0], [0, 0, 0]], float)
    tr, warnings = clean_track(_track(t, p))
    assert np.array_equal(tr.times, [0.0, 0.01, 0.02, 0.03, 0.04])
    assert np.array_equal(tr.positions[:4, 0], [1, 2, 3, 4])  # last of the duplicates kept
    assert np.isnan(tr.positions[4]).all() and np.isnan(tr.orientations[4]).all()
    text = " ".join(warnings)
    assert "out of order" in text and "duplicate" in text and "all-zero" in text


def test_resample_linear_slerp_ffill_and_gaps():
    t = np.array([0.0, 0.1, 0.2, 0.6, 0.7])
    p = np.column_stack([t * 10, np.zeros(5), np.ones(5)])
    rots = Rotation.from_euler("z", np.array([0.0, 0.2, 0.4, 1.2, 1.4])[:, None]).as_quat()
    tr = _track(t, p, rots)
    grid = np.round(np.arange(0, 0.71, 0.05), 6)
    pos, quat = resample_track(tr, grid, "linear", max_gap_s=0.15)
    assert pos[1, 0] == pytest.approx(0.5)  # halfway between 0 and 1
    yaw = Rotation.from_quat(quat[1]).as_euler("xyz")[2]
    assert yaw == pytest.approx(0.1)  # SLERP halfway between 0 and 0.2 rad
    gap = (grid > 0.2) & (grid < 0.6)
    assert np.isnan(pos[gap]).all() and np.isfinite(pos[~gap]).all()
    pos_f, _ = resample_track(tr, grid, "ffill", max_gap_s=0.15)
    assert pos_f[1, 0] == pytest.approx(0.0) and pos_f[3, 0] == pytest.approx(1.0)
    assert np.isnan(pos_f[grid == 0.4]).all()  # last sample 0.2 s old > max gap


def test_rolling_mean_and_windowed_derivative_in_physical_units():
    dt = 0.01
    t = np.arange(200) * dt
    x = 3.0 * t**2  # x' = 6 t, x'' = 6
    v = windowed_derivative(x, dt, 3)
    assert np.allclose(v[3:-3], 6 * t[3:-3])
    a = windowed_derivative(v, dt, 3)
    assert np.allclose(a[6:-6], 6.0)
    assert np.isnan(v[:3]).all() and np.isnan(v[-3:]).all()
    y = np.arange(10.0)
    y[5] = np.nan
    m = rolling_mean(y, 3)
    assert m[2] == pytest.approx(2.0) and np.isnan(m[4:7]).all() and m[8] == pytest.approx(8.0)


def test_split_at_datum_finds_rests():
    dt = 0.01
    n = 1000
    p = np.zeros((n, 3))
    p[:, :2] = [0.94, 0.32]
    p[150:400, 0] = -1.0  # away
    p[450:460, 0] = -1.0  # a brief exit: no split (the rest after it is only 0.5 s long... )
    p[520:700, 0] = -1.0
    segs = split_at_datum(p, dt, (0.94, 0.32), (0.05, 0.05), 1.0)
    # rests: [0,150) 1.5 s, [400,450) too short, [460,520) too short, [700,1000) 3 s
    assert [(s.rest_start, s.end) for s in segs] == [(0, 700), (700, 1000)]
    assert segs[-1].last and not segs[0].last


def test_hemisphere_continuity_and_split():
    q = Rotation.from_euler("z", np.linspace(0, 0.5, 6)[:, None]).as_quat()
    q[2] *= -1
    q[4] *= -1
    h = continuous_hemisphere(-q)
    assert (np.einsum("ij,ij->i", h[1:], h[:-1]) > 0).all() and h[0, 3] > 0
    ids = [f"s:{i:03d}" for i in range(20)]
    a, b = split_train_val(ids, 0.2, seed=3), split_train_val(ids, 0.2, seed=3)
    assert a == b and sum(v == "val" for v in a.values()) == 4
    assert sum(v == "val" for v in split_train_val(ids[:3], 0.1, 0).values()) == 1


def test_assemble_features_relative_and_release_signal():
    n = 50
    times = 1.7e9 + np.arange(n) * 0.01
    pe = np.column_stack([np.linspace(1, 0, n), np.full(n, 0.3), np.ones(n)])
    qe = np.tile([0, 0, 0, -1.0], (n, 1))
    feats, origin, rstep = assemble_features(
        times, pe, qe, 10, 40, times[20] + 0.004, np.array([-1.0, 0.5, 0.0]), 100.0
    )
    assert feats.shape == (31, 12) and np.allclose(origin, pe[10])
    assert np.allclose(feats[:, 0], np.arange(31) / 100)
    assert np.allclose(feats[0, 1:4], 0) and rstep == 11
    assert feats[rstep - 1, 8] == 0 and feats[rstep:, 8].min() == 1
    assert np.allclose(feats[:, 9:12], np.array([-1.0, 0.5, 0.0]) - pe[10])
    assert (feats[:, 7] > 0).all()


def _drag_flight(k=0.17, p0=(0.8, 0.3, 1.4), v0=(-3.0, 0.2, 1.6), g=9.81):
    """Reference flight with scipy's solve_ivp (independent of mimic.preprocess.target's RK4)."""

    def rhs(_t, s):
        v = s[3:]
        return np.concatenate([v, -k * np.linalg.norm(v) * v - [0, 0, g]])

    def hit(_t, s):
        return s[2]

    hit.terminal, hit.direction = True, -1
    sol = solve_ivp(
        rhs, (0, 5), np.r_[p0, v0], rtol=1e-10, atol=1e-12, events=hit, dense_output=True
    )
    return sol


def test_drag_fit_finds_the_true_crossing_and_parabola_misses():
    sol = _drag_flight()
    tau = np.arange(0, 0.5, 0.01)
    rng = np.random.default_rng(0)
    p = sol.sol(tau)[:3].T + rng.normal(0, 0.0003, (len(tau), 3))
    truth = sol.y_events[0][0][:3]
    drag = fit_drag(tau, p, 0.0)
    par = fit_parabola(tau, p, 0.0)
    err_drag = np.linalg.norm(drag.target[:2] - truth[:2])
    err_par = np.linalg.norm(par.target[:2] - truth[:2])
    assert err_drag < 0.01
    assert err_par > 0.03 and err_par > 5 * err_drag
    assert drag.drag_k == pytest.approx(0.17, rel=0.2)
    known = fit_drag(tau, p, 0.0, drag_k=0.17)
    assert np.linalg.norm(known.target[:2] - truth[:2]) < 0.005
    with pytest.raises(TargetError) as err:
        fit_drag(tau, p, 5.0)
    assert err.value.code == "no_plane_crossing"
    with pytest.raises(TargetError) as err:
        fit_parabola(tau, p, 5.0)
    assert err.value.code == "no_plane_crossing"


def test_motion_start_and_net_passed_on_synthetic_signals():
    from mimic.preprocess.config import EventsConfig
    from mimic.preprocess.events import EventError, find_motion_start, find_net_passed

    cfg = EventsConfig()
    v = np.zeros(300)
    v[100:200] = np.linspace(0.0, 2.0, 100)  # starts moving at index 100
    assert find_motion_start(v, 0, 300, cfg) in (100, 101)
    with pytest.raises(EventError) as err:
        find_motion_start(np.zeros(50), 0, 50, cfg)
    assert err.value.code == "no_motion"
    times = 1.7e9 + np.arange(100) * 0.01
    p = np.zeros((100, 3))
    p[:, 0] = 1.0 - 0.05 * np.arange(100)  # x decreases 5 cm per step along -x
    i, t = find_net_passed(times, p, np.array([-0.06, 0.3, 0.4]), 0, 100, cfg)
    assert i == 22 and t == pytest.approx(times[21] + 0.2 * 0.01, abs=1e-6)
    with pytest.raises(EventError) as err:
        find_net_passed(times, p, np.array([-10.0, 0.3, 0.4]), 0, 100, cfg)
    assert err.value.code == "net_not_passed"

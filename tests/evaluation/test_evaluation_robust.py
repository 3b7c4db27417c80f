"""The robust release-state estimator and drag flight (issue 15) against closed forms, a second
solver (solve_ivp), the simulator's truth, and through evaluate()."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mimic.evaluation import METRIC_KEYS, evaluate, write_result
from mimic.evaluation.ballistics import (
    RELEASE_WINDOW,
    drag_landing,
    landing_point,
    object_points,
    release_instant,
    release_state,
    robust_landing,
    robust_polyfit,
    robust_release_state,
)
from mimic.evaluation.evaluate import plane_height, throw_physics
from mimic.features import POS, QUAT, G
from mimic.mocap_sim import simulate_to_file
from mimic.mocap_sim.families import family_options
from mimic.physics import GRAVITY
from mimic.preprocess import preprocess
from tests.helpers.evaluation import ReplayPolicy, tiny_dataset

DT = 0.01


def cubic_throw(n: int = 60, release: int = 40, quat: np.ndarray | None = None) -> np.ndarray:
    """A trajectory whose position is a known cubic of time; release at ``release``."""
    t = np.arange(n) * DT
    seq = np.zeros((n, 12))
    seq[:, 0] = t
    seq[:, POS] = np.c_[0.1 + 2.0 * t + 3.0 * t**2 - 4.0 * t**3, -0.5 * t + t**3, 1.5 * t**2]
    seq[:, QUAT] = [0.0, 0.0, 0.0, 1.0] if quat is None else quat
    seq[release:, G] = 1.0
    return seq


def cubic_state(s: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity of ``cubic_throw`` at fractional step ``s``."""
    t = s * DT
    p = np.array([0.1 + 2.0 * t + 3.0 * t**2 - 4.0 * t**3, -0.5 * t + t**3, 1.5 * t**2])
    v = np.array([2.0 + 6.0 * t - 12.0 * t**2, -0.5 + 3 * t**2, 3.0 * t])
    return p, v


def ivp_landing(p0: np.ndarray, v0: np.ndarray, k: float, plane: float, g: float) -> np.ndarray:
    """Independent drag flight: solve_ivp (DOP853, tight tolerances) with a plane event."""

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        v = y[3:]
        return np.r_[v, -k * np.linalg.norm(v) * v - [0.0, 0.0, g]]

    def hit(_t: float, y: np.ndarray) -> float:
        return y[2] - plane

    hit.terminal, hit.direction = True, -1
    sol = solve_ivp(rhs, (0, 5), np.r_[p0, v0], method="DOP853", events=hit, rtol=1e-12,
                    atol=1e-12)  # fmt: skip
    return sol.y_events[0][0, :3]


# ------------------------------------------------------------------------------- estimator


def test_release_instant_interpolates_the_signal():
    g = np.r_[np.zeros(10), np.ones(5)]
    assert release_instant(g) == pytest.approx(9.5)  # a 0/1 signal: the middle of the step
    g2 = g.copy()
    g2[9] = 0.3  # rollouts: 0.3 -> 1.0 crosses 0.5 at 9 + 0.2 / 0.7
    assert release_instant(g2) == pytest.approx(9 + 0.2 / 0.7)
    assert release_instant(np.zeros(5)) is None and release_instant(np.ones(5)) == 0.0


def test_cubic_motion_gives_the_exact_state_at_the_release_instant():
    st = robust_release_state(cubic_throw())
    p, v = cubic_state(39.5)
    assert st.step == 40 and st.instant == pytest.approx(39.5)
    np.testing.assert_allclose(st.position, p, atol=1e-10)
    np.testing.assert_allclose(st.velocity, v, atol=1e-8)
    # the paper's one-step difference is the secant of step 39..40, not the velocity there
    _, _, v_paper = release_state(cubic_throw())
    assert np.linalg.norm(v_paper - cubic_state(40)[1]) > 1e-3


def test_window_is_cut_at_the_ends():
    seq = cubic_throw(n=44, release=42)  # only one step after the release step
    st = robust_release_state(seq)
    p, v = cubic_state(41.5)
    np.testing.assert_allclose(st.velocity, v, atol=1e-8)
    np.testing.assert_allclose(st.position, p, atol=1e-10)
    with pytest.raises(ValueError, match="never releases"):
        robust_release_state(np.zeros((10, 12)))


def test_object_point_follows_the_orientation():
    rot = Rotation.from_euler("zyx", [0.4, -0.2, 0.9])
    seq = cubic_throw(quat=rot.as_quat())
    off = np.array([0.025, 0.0, -0.06])
    pts = object_points(seq, off)
    np.testing.assert_allclose(pts - seq[:, POS], np.tile(rot.apply(off), (len(seq), 1)))
    # a hand turning about z at w rad/s moves the object at w x R o on top of its own motion
    w = 3.0
    t = np.arange(60) * DT
    spin = Rotation.from_euler("z", (w * t)[:, None])
    seq = cubic_throw(quat=spin.as_quat())
    st = robust_release_state(seq, off)
    s = 39.5 * DT
    r_o = Rotation.from_euler("z", w * s).apply(off)
    expect = cubic_state(39.5)[1] + np.cross([0.0, 0.0, w], r_o)
    # the circle is not a polynomial: each side's quadratic over 0.1 s of a 3 rad/s turn
    np.testing.assert_allclose(st.velocity, expect, atol=1e-3)


def test_a_stalled_tracker_does_not_bend_the_velocity():
    seq = cubic_throw()
    clean = robust_release_state(seq)
    bad = seq.copy()
    bad[37:40, POS] = bad[36, POS]  # the tracker stalls for three steps, then catches up
    st = robust_release_state(bad)
    np.testing.assert_allclose(st.velocity, clean.velocity, atol=1e-6)
    lo, hi = 40 - RELEASE_WINDOW[0], 40 + RELEASE_WINDOW[1] + 1
    plain = robust_release_state(bad, robust=False).velocity
    assert np.linalg.norm(plain - clean.velocity) > 0.1  # a plain fit is off by decimetres/s
    # and noise under the floor keeps every weight: the plain least-squares fit
    rng = np.random.default_rng(1)
    pts = seq[lo:hi, POS] + 0.0005 * rng.standard_normal((hi - lo, 3))
    np.testing.assert_allclose(
        robust_polyfit(np.arange(lo, hi) - 39.5, pts, 3),
        np.polyfit(np.arange(lo, hi) - 39.5, pts, 3),
        atol=1e-12,
    )


def kinked_throw(n: int = 60, release: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A release where the arm stops pushing and the wrist stops turning (as the independent
    generator's): the tool's path is C1 with its acceleration jumping from +20 to −30 m/s² at the
    release instant (step 39.5), the tool turns at 4 rad/s about y until then and not after.
    The bottle, 0.2 m below the tool, leaves with the tool's velocity (the rate it carries from
    the release on is 0). Returns the trajectory, the bottle's true position and velocity."""
    t = np.arange(n) * DT
    tr = 39.5 * DT
    v0, a_before, a_after = np.array([2.5, 0.1, 1.2]), 20.0, -30.0
    u = v0 / np.linalg.norm(v0)
    dt_ = t - tr
    acc = np.where(dt_ < 0, a_before, a_after)
    pos = 0.1 + v0 * dt_[:, None] + 0.5 * (acc * dt_**2)[:, None] * u
    angle = np.where(dt_ < 0, 4.0 * dt_, 0.0)
    rot = Rotation.from_euler("y", angle[:, None])
    seq = np.zeros((n, 12))
    seq[:, 0] = t
    seq[:, POS] = pos
    seq[:, QUAT] = rot.as_quat()
    seq[release:, G] = 1.0
    off = np.array([0.0, 0.0, -0.2])
    return seq, 0.1 + off, v0


def test_a_kinked_release_gives_the_bottle_its_carried_velocity():
    seq, p_true, v_true = kinked_throw()
    off = np.array([0.0, 0.0, -0.2])
    st = robust_release_state(seq, off)
    np.testing.assert_allclose(st.position, p_true, atol=1e-9)
    np.testing.assert_allclose(st.velocity, v_true, atol=1e-6)
    # one polynomial across the release bends toward the mean of the two sides: dm/s off
    old = robust_release_state(seq, off, knot=False, window=(6, 6))
    assert np.linalg.norm(old.velocity - v_true) > 0.2
    # and with the turn continuing through the release, its rate is added: w x R o
    t = np.arange(len(seq)) * DT
    turning = seq.copy()
    turning[:, QUAT] = Rotation.from_euler("y", (4.0 * (t - 0.395))[:, None]).as_quat()
    st = robust_release_state(turning, off)
    np.testing.assert_allclose(st.velocity, v_true + np.cross([0, 4.0, 0], off), atol=1e-6)


# ------------------------------------------------------------------------------- flight


def test_drag_free_flight_is_the_parabola():
    p = np.array([[0.1, -0.2, 1.2], [0.0, 0.0, 0.3], [0.5, 0.5, -0.2]])
    v = np.array([[3.0, 4.0, 0.0], [2.0, -1.0, 3.5], [1.0, 0.0, 4.0]])
    np.testing.assert_allclose(drag_landing(p, v, -0.4), landing_point(p, v, -0.4), atol=1e-9)


@pytest.mark.parametrize("k", [0.05, 0.15, 0.4])
def test_drag_flight_matches_an_independent_solver(k):
    p0, v0 = np.array([0.2, 0.1, 1.25]), np.array([-2.6, 0.3, 1.1])
    land = drag_landing(p0, v0, -0.1, k, 9.81)
    np.testing.assert_allclose(land, ivp_landing(p0, v0, k, -0.1, 9.81), atol=1e-6)
    assert np.linalg.norm(land[:2] - landing_point(p0, v0, -0.1, 9.81)[:2]) > 0.02 * k / 0.05


def test_no_crossing_is_nan():
    land = drag_landing(np.array([[0, 0, 0.0], [0, 0, 1.0]]), np.array([[1, 0, 0.5], [1, 0, 0]]),
                        0.5, 0.1)  # fmt: skip
    assert np.isnan(land[0]).all() and np.isfinite(land[1]).all()


def test_robust_landing_of_a_never_released_trajectory():
    st, land = robust_landing(np.zeros((10, 12)), -0.5)
    assert st is None and np.isnan(land).all()


# ------------------------------------------------------------------------------- truth


@pytest.fixture(scope="module")
def arrival_session(tmp_path_factory):
    """A small simulated session with arrival-time stamps, pre-processed with no config."""
    tmp = tmp_path_factory.mktemp("arrival")
    path = tmp / "arrival.bag"
    truth = simulate_to_file(path, 12, 5, **family_options("arrival"))
    ds = preprocess([path], out=tmp / "ds", figures=False).dataset
    return ds, truth


def test_demo_landing_matches_the_simulator_truth(arrival_session):
    ds, truth = arrival_session
    rows = [t for t in truth["demos"] if t["kind"] == "ok"]
    robust, paper, speed = [], [], []
    for d in ds.kept("all"):
        t = min(rows, key=lambda r: abs(r["motion_start"] - d.start_time))
        seq, plane = ds.sequence(d.id), plane_height(ds, d)
        true = np.asarray(t["target"])[:2] - np.asarray(d.origin)[:2]
        k, off = d.extra["drag_k"], d.extra["object_offset"]
        st, land = robust_landing(seq, plane, k, off, 9.81)
        robust.append(np.linalg.norm(land[:2] - true))
        speed.append(np.linalg.norm(st.velocity - t["release_velocity"]))
        _, p, v = release_state(seq)
        paper.append(np.linalg.norm(landing_point(p, v, plane, GRAVITY)[:2] - true))
    assert len(robust) >= 8
    assert np.median(robust) < 0.03 and np.max(robust) < 0.08
    # the knot costs a little variance on the simulator's motion, smooth through the release
    # (0.01 m/s without it); the independent generator's kinked release below needs it
    assert np.median(speed) < 0.08
    assert np.median(robust) < 0.5 * np.median(paper)


def test_true_release_state_lands_on_the_true_target(arrival_session):
    _, truth = arrival_session
    for t in (t for t in truth["demos"] if t["kind"] == "ok"):
        land = drag_landing(t["release_position"], t["release_velocity"],
                            truth["target_plane_z"], t["drag_k"], 9.81)  # fmt: skip
        np.testing.assert_allclose(land[:2], t["target"][:2], atol=2e-3)


# ------------------------------------------------------------------------------- evaluate


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return tiny_dataset(tmp_path_factory.mktemp("robust") / "ds", physics=True)


def test_physics_demo_k_for_demos_session_median_for_rollouts(dataset, tmp_path):
    ph = throw_physics(dataset)
    train = dataset.kept("train")
    assert ph.drag_k == pytest.approx(np.median([d.extra["drag_k"] for d in train]))
    np.testing.assert_allclose(
        ph.object_offset, np.median([d.extra["object_offset"] for d in train], axis=0)
    )
    assert ph.demo_k["demo03"] == pytest.approx(0.16)
    bare = throw_physics(tiny_dataset(tmp_path / "bare"))
    assert bare.drag_k == 0.0 and bare.object_offset is None


def test_perfect_and_shifted_policies(dataset):
    res = evaluate(ReplayPolicy(dataset), dataset, "all")
    m = res.metrics
    assert list(m) == list(METRIC_KEYS)
    rows = res.per_demo
    # the same trajectory flown with the demo's k vs the session's: close, not identical
    assert m["throw_error_robust"] < 0.05
    assert m["target_miss"] == pytest.approx(rows["target_miss"].mean())
    assert m["target_miss_demo"] == pytest.approx(rows["target_miss_demo"].mean())
    assert res.info["throw_physics"]["drag_k_rollout"] == pytest.approx(rows["drag_k_rollout"][0])
    shifted = evaluate(ReplayPolicy(dataset, offset=(0.05, 0.0, 0.0)), dataset, "all")
    d = (shifted.per_demo["landing_rollout_robust_x"] - rows["landing_rollout_robust_x"]).to_numpy()
    np.testing.assert_allclose(d, 0.05, atol=1e-9)  # a rigid shift moves the landing by it


def test_never_released_rollouts_have_infinite_target_miss(dataset, tmp_path):
    res = evaluate(ReplayPolicy(dataset, release=False), dataset, "val")
    m = res.metrics
    assert m["target_miss"] == np.inf and m["throw_error_robust"] == np.inf
    assert np.isnan(m["target_miss_released"]) and np.isfinite(m["target_miss_demo"])
    out, csv = write_result(res, tmp_path / "metrics.json")
    data = json.loads(out.read_text())
    assert data["target_miss"] is None and data["throw_error_robust"] is None
    rows = pd.read_csv(csv)
    assert {"target_miss", "throw_error_robust", "drag_k_demo", "target_x"} <= set(rows.columns)


def test_demo_landing_on_the_independent_generator(tmp_path):
    """The estimator on data mimic did not make (``shared/tools/independent_session.py``), given
    the true release time and a drag k that flies the true release state to the true crossing:
    its own error, the labels aside. The generator's release is kinked (arm and wrist stop at
    it) and its bottle leaves with the tool's translational velocity."""
    import subprocess
    import sys

    from tests.conftest import REPO

    gen = REPO.parent / "shared" / "tools" / "independent_session.py"
    if not gen.exists():
        pytest.skip(f"independent generator not found at {gen}")
    bag = tmp_path / "s.bag"
    cmd = [sys.executable, str(gen), str(bag), "--seed", "5", "--demos", "10"]
    subprocess.run(cmd, check=True, capture_output=True)
    truth = json.loads((tmp_path / "s.bag.truth.json").read_text())
    ds = preprocess([bag], out=tmp_path / "ds", figures=False).dataset
    rows = [t for t in truth["demos"] if t["status"] == "valid"]
    pairs = [
        (d, min(rows, key=lambda r: abs(r["release_time"] - d.release_time)))
        for d in ds.kept("all")
    ]
    clock = float(np.median([d.release_time - t["release_time"] for d, t in pairs]))
    new, old = [], []
    for d, t in pairs:
        seq, plane, origin = ds.sequence(d.id), plane_height(ds, d), np.asarray(d.origin)
        true = np.asarray(t["target"]) - origin
        p0, v0 = np.asarray(t["release_position"]) - origin, np.asarray(t["release_velocity"])
        ks = np.linspace(0.0, 0.4, 401)  # the k whose flight of the true state lands on the truth
        lands = drag_landing(np.tile(p0, (len(ks), 1)), np.tile(v0, (len(ks), 1)), plane, ks)
        k = ks[np.argmin(np.linalg.norm(lands[:, :2] - true[:2], axis=1))]
        s = (t["release_time"] + clock - d.start_time) * ds.rate_hz
        off = d.extra["object_offset"]
        for out, kw in ((new, {}), (old, {"knot": False, "window": (6, 6)})):
            st = robust_release_state(seq, off, instant=s, **kw)
            land = drag_landing(st.position, st.velocity, plane, k)
            out.append(np.linalg.norm(land[:2] - true[:2]))
    assert len(new) >= 7
    assert np.median(new) < 0.03 and np.max(new) < 0.06
    assert np.median(old) > 0.04  # one polynomial through the kink, the wrist's rate before it

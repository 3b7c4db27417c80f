"""Shared facts flow through every stage: a non-default release threshold (0.3), step rate (50 Hz)
and trigger tolerance (0.02 rad) give the same release step and trigger instant in the policy's
plan, the metrics, the planner, TRAJ.json, the URScript and the MuJoCo simulation; TRAJ.json
round-trips exactly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mimic.dataset import DemoInfo, load_dataset, write_dataset
from mimic.evaluation import evaluate
from mimic.evaluation.ballistics import (
    release_instant,
    release_state,
    robust_release_state,
    trajectory_landing,
)
from mimic.evaluation.metrics import step_errors
from mimic.features import FEATURES, POS, QUAT, TARGET, G, release_index
from mimic.plan import plan_from_features, read_plan_csv, write_plan_csv
from mimic.robot import (
    RobotConfig,
    load_robot_config,
    plan_trajectory,
    reference_throw,
    urscript,
    write_trajectory_json,
)
from mimic.robot.export import release_sample, servo_samples
from mimic.robot.traj_json import (
    TrajFileError,
    from_stamp,
    read_traj_json,
    to_stamp,
    traj_document,
    write_traj_json,
)
from mimic.robot.trigger import first_instant_within, within
from mimic.robot_sim import GripperSpec, load_trajectory, simulate_throw, trajectory_dict
from tests.helpers.evaluation import ReplayPolicy

RATE_HZ = 50.0
DT = 1.0 / RATE_HZ
THRESHOLD = 0.3
TOLERANCE = 0.02
#: The joint acceleration limits the paper's timing methods fit this slow reference throw with.
ACCEL_DEG_S2 = [800.0, 800.0, 800.0, 1000.0, 1000.0, 1000.0]
ROBOT_TOML = (
    f"[limits]\nacceleration_deg_s2 = {ACCEL_DEG_S2}\n"
    f"[release]\nthreshold = {THRESHOLD}\ntolerance_rad = {TOLERANCE}\n"
)


def throw_features() -> np.ndarray:
    """A slow reference throw as a feature sequence [T, 12] at 50 Hz whose release signal ramps
    0, 0.2, 0.4, ... 1 (a policy's probability): g > 0.3 two steps before g > 0.5 would."""
    ref = reference_throw(release_speed=1.2, backswing_s=0.75, follow_s=0.4)
    idx = np.arange(0, len(ref), 2)  # 100 Hz -> 50 Hz
    seq = np.zeros((len(idx), len(FEATURES)))
    seq[:, 0] = np.arange(len(idx)) * DT
    seq[:, POS] = ref.positions[idx]
    seq[:, QUAT] = ref.orientations[idx]
    r_ref = int(np.flatnonzero(ref.release[idx] > 0.5)[0])
    seq[:, G] = np.clip((np.arange(len(idx)) - (r_ref - 3)) * 0.2, 0.0, 1.0)
    seq[:, TARGET] = ref.target
    return seq


@pytest.fixture(scope="module")
def seq() -> np.ndarray:
    return throw_features()


@pytest.fixture(scope="module")
def release_step(seq) -> int:
    r = release_index(seq[:, G], THRESHOLD)
    assert r is not None and r != release_index(seq[:, G])  # the threshold matters here
    return r


@pytest.fixture(scope="module")
def robot_config(tmp_path_factory) -> RobotConfig:
    path = tmp_path_factory.mktemp("robot") / "robot.toml"
    path.write_text(ROBOT_TOML)
    return load_robot_config(path)


@pytest.fixture(scope="module")
def planned(seq, robot_config):
    plan = plan_from_features(seq, dt=DT)
    return plan, plan_trajectory(plan, robot_config, method="exact", scale_to_fit=True)


def test_release_index_convention():
    g = np.array([0.0, 0.3, 0.5, 0.7, 1.0])
    assert release_index(g) == 3  # g > 0.5, not >=
    assert release_index(g, 0.3) == 2
    assert release_index(g, 0.0) == 1
    assert release_index(np.zeros(4)) is None


def test_plan_and_metrics_agree_on_the_release(seq, release_step, tmp_path: Path):
    r = release_step
    plan = plan_from_features(seq, dt=DT)
    assert plan.times[1] == pytest.approx(DT)
    assert plan.release_index(THRESHOLD) == r
    write_plan_csv(plan, tmp_path / "plan.csv")
    assert read_plan_csv(tmp_path / "plan.csv").release_index(THRESHOLD) == r
    # the paper's release state: step r, velocity over one 50 Hz step
    r_paper, p, v = release_state(seq, THRESHOLD)
    assert r_paper == r
    np.testing.assert_allclose(v, (seq[r, POS] - seq[r - 1, POS]) / DT, rtol=1e-12)
    assert trajectory_landing(seq, -1.0, threshold=THRESHOLD)[0] == r
    # the robust one: the same step, the instant where g crosses 0.3 (between r - 1 and r)
    st = robust_release_state(seq, threshold=THRESHOLD)
    assert st.step == r
    instant = release_instant(seq[:, G], THRESHOLD)
    assert st.instant == pytest.approx(instant) and r - 1 < instant <= r
    g0, g1 = seq[r - 1, G], seq[r, G]
    assert instant == pytest.approx(r - 1 + (THRESHOLD - g0) / (g1 - g0))
    # the release mismatch thresholds at 0.3 too: a rollout whose g is 0.35 where the demo's
    # is 0.4 agrees at 0.3 (both released) and disagrees at 0.5 only where they straddle it
    roll = seq.copy()
    roll[:, G] = np.where(seq[:, G] > 0.0, seq[:, G] - 0.05, 0.0)
    at_03 = step_errors(seq, roll, THRESHOLD).release_mismatch
    expected = (seq[1:, G] > THRESHOLD) != (roll[1:, G] > THRESHOLD)
    np.testing.assert_array_equal(at_03, expected.astype(float))


def test_evaluate_takes_the_threshold_and_the_dataset_rate(seq, release_step, tmp_path: Path):
    did = "demo00"
    info = DemoInfo(
        id=did,
        source="synthetic",
        split="val",
        origin=[0.0, 0.0, 1.2],
        target=[float(x) for x in seq[0, TARGET] + [0.0, 0.0, 1.2]],
        start_time=0.0,
        release_time=release_step * DT,
    )
    config = {"target": {"plane_z": 0.2}, "events": {"throw_axis": "x"}}
    write_dataset(tmp_path / "ds", [info], {did: seq}, config, rate_hz=RATE_HZ)
    dataset = load_dataset(tmp_path / "ds")
    assert dataset.rate_hz == RATE_HZ
    result = evaluate(ReplayPolicy(dataset), dataset, "val", threshold=THRESHOLD)
    row = result.per_demo.iloc[0]
    assert row["release_step_demo"] == row["release_step_rollout"] == release_step
    default = evaluate(ReplayPolicy(dataset), dataset, "val")
    assert default.per_demo.iloc[0]["release_step_demo"] == release_index(seq[:, G])


def test_robot_toml_threshold_and_tolerance_reach_the_trigger(
    seq, release_step, robot_config, planned
):
    assert robot_config.release.threshold == THRESHOLD
    plan, traj = planned
    rel = traj.release
    assert rel is not None and rel.waypoint == release_step
    assert rel.tolerance == TOLERANCE
    np.testing.assert_allclose(rel.positions, traj.waypoint_positions[release_step])
    # exact timing keeps the plan's 50 Hz stamps (uniformly slowed down at most)
    k = traj.waypoint_times[1] / DT
    np.testing.assert_allclose(traj.waypoint_times, np.arange(len(plan)) * DT * k, atol=1e-9)
    assert rel.waypoint_time == pytest.approx(traj.waypoint_times[release_step])
    # the trigger instant is the first one within 0.02 rad of the release state
    q = lambda t: traj.sample(t)  # noqa: E731
    t_trig = first_instant_within(
        q, traj.duration, rel.positions, TOLERANCE, robot_config.limits.check_rate_hz
    )
    assert rel.time == pytest.approx(t_trig, abs=1e-12) and rel.time < rel.waypoint_time
    assert within(q(np.array([rel.time]))[0], rel.positions, TOLERANCE)
    early = np.linspace(0.0, rel.time - 1e-6, 2000)
    assert not within(q(early), rel.positions, TOLERANCE).any()
    # the default config releases one waypoint later (g > 0.5) with a wider trigger
    default = RobotConfig.model_validate({"limits": {"acceleration_deg_s2": ACCEL_DEG_S2}})
    other = plan_trajectory(plan, default, method="exact", scale_to_fit=True)
    assert other.release.waypoint == release_index(seq[:, G]) != release_step
    assert other.release.tolerance == 0.05


def test_traj_json_urscript_and_simulation_use_the_same_trigger(planned, tmp_path: Path):
    _, traj = planned
    rel = traj.release
    path = tmp_path / "TRAJ.json"
    write_trajectory_json(traj, path)
    back = read_traj_json(path)
    assert back.release.tolerance == TOLERANCE
    assert back.release.time == rel.time and back.release.open_time == rel.open_time
    np.testing.assert_array_equal(back.release.positions, rel.positions)
    # URScript: the thread compares every joint with 0.02 rad; the first streamed sample inside
    # is the first servo sample at or after the trigger instant
    script = urscript(traj)
    assert f"<= {TOLERANCE:.6f}" in script
    t, q = servo_samples(traj)
    k = release_sample(traj, q)
    assert k is not None and t[k - 1] < rel.time <= t[k] + 1e-9
    # MuJoCo: the measured joints come within 0.02 rad when the plan said (to the 1 ms step)
    tr = load_trajectory(path)
    assert tr.release.tolerance == TOLERANCE
    res = simulate_throw(path, gripper=GripperSpec(delay_s=0.0, jitter_s=0.0))
    assert res.released and res.trigger_time is not None
    assert res.trigger_time == pytest.approx(rel.time, abs=2e-3)
    assert res.release_joint_error <= TOLERANCE


def test_hand_made_trajectory_trigger_is_the_planner_s(planned):
    """``trajectory_dict`` (tests, hand-made throws) finds its trigger with the same function."""
    _, traj = planned
    data = trajectory_dict(
        traj.times,
        traj.positions,
        traj.velocities,
        release_index=int(np.searchsorted(traj.times, traj.release.waypoint_time - 1e-9)),
        tolerance=TOLERANCE,
    )
    f = read_traj_json(data)
    spline = load_trajectory(data).spline()
    t_trig = first_instant_within(spline, f.times[-1], f.release.positions, TOLERANCE, 1000.0)
    assert f.release.time == t_trig and f.release.tolerance == TOLERANCE
    assert abs(f.release.time - traj.release.time) < 2e-3  # same path, resampled points


def test_traj_json_round_trip_is_exact(planned, tmp_path: Path):
    _, traj = planned
    doc = traj.to_json()
    path = tmp_path / "TRAJ.json"
    write_traj_json(path, doc)
    back = read_traj_json(path)
    np.testing.assert_array_equal(back.positions, traj.positions)
    np.testing.assert_array_equal(back.velocities, traj.velocities)
    np.testing.assert_array_equal(back.accelerations, traj.accelerations)
    assert np.abs(back.times - traj.times).max() <= 0.5e-9 + 1e-15
    # written again from what was read: the same file, stamp for stamp
    again = traj_document(
        back.times,
        back.positions,
        back.velocities,
        back.accelerations,
        release=back.raw["release"],
        target=back.target,
        timing=back.timing,
        robot_config=back.robot_config,
        extra={k: back.raw[k] for k in ("duration", "summary", "notes")},
    )
    assert json.loads(path.read_text())["points"] == again["points"]
    write_traj_json(tmp_path / "again.json", again)
    assert (tmp_path / "again.json").read_text() == path.read_text()


@pytest.mark.parametrize(
    "seconds", [0.0, 0.02, 0.1, 1.0 / 3.0, 0.9999999996, 1.0000000004, 2.5, 59.999999999, 119.5]
)
def test_stamps_round_to_the_nanosecond_once(seconds):
    stamp = to_stamp(seconds)
    assert 0 <= stamp["nanosec"] < 1_000_000_000
    assert stamp["sec"] * 10**9 + stamp["nanosec"] == round(seconds * 1e9)
    assert to_stamp(from_stamp(stamp)) == stamp
    assert abs(from_stamp(stamp) - seconds) <= 0.5e-9 + 1e-15


@pytest.mark.parametrize(
    ("change", "says"),
    [
        (lambda p: p.update(time_from_start={"sec": 0, "nanosec": 1_000_000_000}), "nanosec"),
        (lambda p: p.update(time_from_start={"sec": "1", "nanosec": 0}), "sec"),
        (lambda p: p.update(time_from_start=True), "time_from_start"),
    ],
)
def test_bad_stamps_are_refused_naming_file_and_field(tmp_path: Path, planned, change, says):
    doc = planned[1].to_json()
    change(doc["points"][-1])
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(TrajFileError, match=says) as info:
        read_traj_json(path)
    assert str(path) in str(info.value)


def test_robot_config_names_drag_k_with_its_unit(tmp_path: Path):
    """``[throw] drag_k`` is k (1/m); the old ``drag_coefficient`` key is a clear error."""
    from mimic.errors import ConfigError

    path = tmp_path / "robot.toml"
    path.write_text("[throw]\ndrag_k = 0.12\n")
    assert load_robot_config(path).throw.drag_k == 0.12
    path.write_text("[throw]\ndrag_coefficient = 0.12\n")
    with pytest.raises(ConfigError, match=r"robot.toml.*drag_coefficient.*renamed.*drag_k"):
        load_robot_config(path)


def test_old_datasets_read_drag_k_from_drag_coefficient(tmp_path: Path):
    """A dataset written before the rename still gives each demo's k (and the planner's)."""
    from mimic.robot.release_physics import dataset_physics

    seq = throw_features()
    info = DemoInfo(id="d0", source="synthetic", split="train", extra={"drag_k": 0.14})
    write_dataset(tmp_path / "ds", [info], {"d0": seq}, {}, rate_hz=RATE_HZ)
    meta = tmp_path / "ds" / "dataset.json"
    data = json.loads(meta.read_text())
    data["demos"][0]["drag_coefficient"] = data["demos"][0].pop("drag_k")
    meta.write_text(json.dumps(data))
    assert load_dataset(tmp_path / "ds").demos[0].extra["drag_k"] == 0.14
    assert dataset_physics(tmp_path / "ds").drag_k == 0.14

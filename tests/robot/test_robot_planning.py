"""Planning a Cartesian plan onto the UR5e: placement, IK path, timing, trigger, export, CLI."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from mimic.cli import app
from mimic.errors import ConfigError, PlanningError
from mimic.plan import CartesianPlan, read_plan_csv, write_plan_csv
from mimic.robot import (
    LimitExceeded,
    RobotConfig,
    load_robot_config,
    plan_trajectory,
    reference_throw,
    ur5e,
    urscript,
    write_trajectory_json,
    write_urscript,
)
from mimic.robot.export import servo_samples
from mimic.robot.ik_path import solve_path
from mimic.robot.placement import place_plan

#: The joint acceleration limits these tests of the paper's methods were written for (800/1000
#: deg/s^2; the default is now 300 deg/s^2, the UR forum's advice, under which the slow reference
#: plan no longer fits as timed: its wrist flick needs ~3x that).
PAPER_ACCEL = (800.0, 800.0, 800.0, 1000.0, 1000.0, 1000.0)
PAPER_TOML = f"[limits]\nacceleration_deg_s2 = {list(PAPER_ACCEL)}\n"


def _cfg() -> RobotConfig:
    return RobotConfig.model_validate({"limits": {"acceleration_deg_s2": PAPER_ACCEL}})


@pytest.fixture(scope="module")
def plan_fast() -> CartesianPlan:
    """Human-like throw: ~1.3 s, ~0.65 m forward swing, release at 2.5 m/s."""
    return reference_throw(release_speed=2.5)


@pytest.fixture(scope="module")
def plan_slow() -> CartesianPlan:
    """The same path thrown at 1.2 m/s after a slower backswing: fits the UR5e as timed."""
    return reference_throw(release_speed=1.2, backswing_s=0.75, follow_s=0.4)


@pytest.fixture(scope="module")
def retimed(plan_fast):
    return plan_trajectory(plan_fast, _cfg(), method="retime")


@pytest.fixture(scope="module")
def exact_slow(plan_slow):
    return plan_trajectory(plan_slow, _cfg(), method="exact")


def _tcp(cfg: RobotConfig, q: np.ndarray) -> np.ndarray:
    return ur5e.fk(q, tool=cfg.tool.matrix())


def test_reference_throw_is_human_like(plan_fast):
    v = np.linalg.norm(np.diff(plan_fast.positions, axis=0), axis=1) / 0.01
    r = plan_fast.release_index()
    assert 1.0 < plan_fast.times[-1] < 1.8
    assert abs(v[r - 1] - 2.5) < 0.15  # speed at release
    swing = np.linalg.norm(plan_fast.positions[r] - plan_fast.positions[:r], axis=1).max()
    assert 0.5 < swing < 0.8
    assert plan_fast.positions[r, 0] < 0  # thrown along the mocap's -x


def test_placement_anchors_at_start_pose(plan_fast):
    cfg = _cfg()
    cfg.placement.smooth_window_s = 0.0  # the bare placement formula
    placed = place_plan(plan_fast, cfg)
    start = cfg.start_pose()
    assert np.allclose(placed.poses[0], start, atol=1e-12)
    c = Rotation.from_euler("z", 180, degrees=True)
    expect = start[:3, 3] + c.apply(plan_fast.positions - plan_fast.positions[0])
    assert np.allclose(placed.poses[:, :3, 3], expect, atol=1e-12)
    # the throw axis -x of the mocap becomes the robot's +x
    r = plan_fast.release_index()
    assert placed.poses[r, 0, 3] > placed.poses[0, 0, 3]
    # orientation: the rotation relative to the first waypoint is carried over
    rel = Rotation.from_quat(plan_fast.orientations)
    d_plan = (rel[40] * rel[0].inv()).magnitude()
    d_robot = Rotation.from_matrix(placed.poses[40, :3, :3] @ start[:3, :3].T).magnitude()
    assert abs(d_plan - d_robot) < 1e-9
    assert np.allclose(placed.target, start[:3, 3] + c.apply(plan_fast.target), atol=1e-12)


def test_smoothing_removes_mocap_noise_keeps_smooth_paths(plan_fast):
    cfg, raw = _cfg(), _cfg()
    raw.placement.smooth_window_s = 0.0
    clean = place_plan(plan_fast, raw).poses[:, :3, 3]
    # a smooth (minimum-jerk) path is practically unchanged ...
    assert np.abs(place_plan(plan_fast, cfg).poses[:, :3, 3] - clean).max() < 1e-3
    # ... while mocap-like noise (0.2 mm, 0.002 rad) is removed from the second derivative
    rng = np.random.default_rng(0)
    rot = Rotation.from_quat(plan_fast.orientations) * Rotation.from_rotvec(
        rng.normal(0, 0.002, (len(plan_fast), 3))
    )
    noisy = CartesianPlan(
        plan_fast.times,
        plan_fast.positions + rng.normal(0, 2e-4, plan_fast.positions.shape),
        rot.as_quat(),
        plan_fast.release,
        plan_fast.target,
    )

    def accel_noise(c: RobotConfig) -> float:
        p = place_plan(noisy, c).poses[:, :3, 3]
        return float(np.abs(np.diff(p - clean, 2, axis=0) / 1e-4).max())

    assert accel_noise(cfg) < 0.2 * accel_noise(raw)
    path = solve_path(place_plan(noisy, cfg), cfg)
    jerky = solve_path(place_plan(noisy, raw), raw)
    assert (
        np.abs(np.diff(path.q, 2, axis=0)).max() < 0.2 * np.abs(np.diff(jerky.q, 2, axis=0)).max()
    )


def test_ik_path_is_continuous_on_one_branch(plan_fast):
    cfg = _cfg()
    path = solve_path(place_plan(plan_fast, cfg), cfg)
    assert np.allclose(path.q[0], cfg.start_joints(), atol=1e-9)
    assert np.abs(np.diff(path.q, axis=0)).max() < 0.1
    err = ur5e.pose_error(_tcp(cfg, path.q), place_plan(plan_fast, cfg).poses)
    assert err.max() < 1e-6
    assert min(path.singularity.values()) > 0.05


def test_retime_fits_limits_and_matches_duration(retimed):
    cfg = retimed.config
    s = retimed.summary
    demo, opt = s["demonstrated_duration"], s["time_optimal_duration"]
    if opt < demo:  # stretched uniformly to the demonstrated duration
        assert abs(retimed.duration - demo) < 1e-9 and s["time_scale"] > 1
    else:  # the demonstration is faster than possible: time-optimal kept, and said so
        assert abs(retimed.duration - opt) < 1e-9 and s["time_scale"] == 1.0
        assert any("faster than the arm can follow" in n for n in retimed.notes)
    # independent dense check at 5 kHz: finite-difference speeds and sampled accelerations
    t = np.linspace(0, retimed.duration, int(retimed.duration * 5000) + 1)
    q = retimed.sample(t)
    fd = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert (fd <= cfg.limits.velocity * 1.001).all()
    assert (np.abs(retimed.sample(t, 2)) <= cfg.limits.acceleration * 1.001).all()
    assert np.allclose(retimed.sample([0.0], 1), 0, atol=1e-6)  # starts at rest
    assert np.allclose(retimed.sample([retimed.duration], 1), 0, atol=1e-6)  # ends at rest
    # the retimed path is the planned path: its end is the last waypoint's pose
    assert np.allclose(q[-1], retimed.waypoint_positions[-1], atol=1e-6)


def test_exact_hits_every_waypoint_at_its_time(exact_slow, plan_slow):
    cfg = exact_slow.config
    assert exact_slow.summary["time_scale"] == 1.0
    t = np.arange(len(plan_slow)) / 100.0
    assert np.allclose(exact_slow.waypoint_times, t)
    q = exact_slow.sample(t)
    placed = place_plan(plan_slow, cfg)
    assert ur5e.pose_error(_tcp(cfg, q), placed.poses).max() < 1e-6
    assert exact_slow.report.velocity_ratio <= 1.0 and exact_slow.report.acceleration_ratio <= 1.0
    # the tool speed at the release waypoint is the demonstrated one (exact timing keeps it)
    r = exact_slow.release
    assert abs(np.linalg.norm(r.waypoint_tool_velocity) - 1.2) < 0.05


def test_release_trigger_every_joint_within_tolerance(exact_slow, retimed, plan_slow, plan_fast):
    for traj, plan in ((exact_slow, plan_slow), (retimed, plan_fast)):
        r = traj.release
        cfg = traj.config
        w = plan.release_index(0.5)
        assert r.waypoint == w
        assert np.allclose(r.positions, traj.waypoint_positions[w])
        q_at = traj.sample([r.time])[0]
        assert np.abs(q_at - r.positions).max() <= 0.05 + 1e-9
        # just before, at least one joint is still outside: the trigger is the first crossing
        earlier = traj.sample(np.linspace(0, r.time - 1e-4, 2000))
        assert (np.abs(earlier - r.positions).max(axis=1) > 0.05).all()
        assert r.time <= r.waypoint_time
        # tool velocity = finite difference of the TCP position
        h = 1e-5
        p = _tcp(cfg, traj.sample([r.time - h, r.time + h]))[:, :3, 3]
        assert np.allclose((p[1] - p[0]) / (2 * h), r.tool_velocity, atol=1e-4)
        assert r.tool_velocity[0] > 0.3 and r.tool_velocity[2] > 0.2  # forward (+x) and upward


def test_export_json_and_urscript(retimed, tmp_path):
    out = tmp_path / "traj.json"
    script = tmp_path / "throw.script"
    write_trajectory_json(retimed, out)
    write_urscript(retimed, script)
    data = json.loads(out.read_text())
    assert data["format"] == "mimic-joint-trajectory" and data["version"] == 1
    assert data["joint_names"] == list(ur5e.JOINT_NAMES)
    pts = data["points"]
    stamps = np.array(
        [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in pts]
    )
    assert np.all(np.diff(stamps) > 0) and abs(stamps[-1] - retimed.duration) < 1e-8
    assert all(len(p[k]) == 6 for p in pts for k in ("positions", "velocities", "accelerations"))
    rel = data["release"]
    assert rel["tolerance"] == 0.05 and rel["waypoint"] == retimed.release.waypoint
    assert len(rel["positions"]) == 6 and len(rel["tool_velocity"]) == 3
    assert len(data["target"]) == 3 and data["timing"] == "retime"
    assert RobotConfig.model_validate(data["robot_config"]) == retimed.config

    text = script.read_text()
    lines = text.splitlines()
    servo = [i for i, ln in enumerate(lines) if ln.strip().startswith("servoj(")]
    t, q = servo_samples(retimed)
    assert len(servo) == len(t) == int(np.ceil(retimed.duration * 500 - 1e-9)) + 1
    assert np.allclose(np.diff(t)[:-1], 0.002) and 0 < t[-1] - t[-2] <= 0.002 + 1e-12
    assert "movej(" in text and text.rstrip().endswith("end")
    opens = [i for i, ln in enumerate(lines) if "set_tool_digital_out(0, True)" in ln]
    assert len(opens) == 1
    # the trigger watches the measured joints in a thread, against the trigger state
    cond = lines[opens[0] - 1]
    assert "get_actual_joint_positions()" in lines[opens[0] - 2] and cond.strip().startswith("if")
    found = re.findall(r"norm\(q\[(\d)\] - (-?[\d.]+)\) <= ([\d.]+)", cond)
    assert [int(j) for j, _, _ in found] == list(range(6))
    assert np.allclose([float(x) for _, x, _ in found], rel["positions"], atol=1e-6)
    assert all(abs(float(tl) - rel["tolerance"]) < 1e-9 for _, _, tl in found)
    assert "run release_thread()" in text and "kill release_watch" in text

    def arr(line: str) -> np.ndarray:
        return np.array([float(x) for x in re.search(r"\[(.*?)\]", line).group(1).split(",")])

    assert np.allclose(arr(lines[servo[0]]), retimed.sample([0.0])[0], atol=1e-6)
    assert np.allclose(arr(lines[servo[-1]]), retimed.sample([retimed.duration])[0], atol=1e-6)


def test_exported_points_end_at_rest():
    # a plan that still moves at its last waypoint: exact adds a braking tail, exported too
    plan = reference_throw(release_speed=1.2, backswing_s=0.75, follow_s=0.4, hold_s=0.0)
    n = len(plan) - 12  # cut inside the follow-through
    cut = CartesianPlan(
        plan.times[:n], plan.positions[:n], plan.orientations[:n], plan.release[:n], plan.target
    )
    traj = plan_trajectory(cut, _cfg(), method="exact")
    assert traj.duration > traj.waypoint_times[-1]
    assert any("braking to rest" in note for note in traj.notes)
    assert abs(traj.times[-1] - traj.duration) < 1e-12
    assert np.allclose(traj.velocities[-1], 0, atol=1e-9)
    assert np.all(np.isin(np.round(traj.waypoint_times, 9), np.round(traj.times, 9)))
    assert traj.report.acceleration_ratio <= 1


def test_human_release_speeds_against_ur5e_limits(plan_slow):
    cfg = _cfg()
    # 1.2 m/s: the demonstrated timing fits as it is
    slow = plan_trajectory(plan_slow, cfg, method="exact")
    assert slow.summary["time_scale"] == 1.0
    # 2.7 m/s (typical of the simulated compact sessions): the arm cannot follow the
    # demonstrated timing: refused, with the smallest slow-down that fits
    fast = reference_throw(release_speed=2.7)
    with pytest.raises(LimitExceeded, match=r"slow-down that fits is x\d\.\d+") as info:
        plan_trajectory(fast, cfg, method="exact")
    k = info.value.scale
    assert 1.2 < k < 3.0
    scaled = plan_trajectory(fast, cfg, method="exact", scale_to_fit=True)
    assert abs(scaled.summary["time_scale"] - k) < 1e-9
    assert np.allclose(scaled.waypoint_times, k * np.arange(len(fast)) / 100)
    assert scaled.report.velocity_ratio <= 1 and scaled.report.acceleration_ratio <= 1
    # ... slowed down uniformly, the release speed drops by the same factor
    assert abs(np.linalg.norm(scaled.release.waypoint_tool_velocity) - 2.7 / k) < 0.1
    # retime: the time-optimal profile redistributes the speed along the path, so it fits in far
    # less time than the uniform slow-down ...
    retimed = plan_trajectory(fast, cfg, method="retime")
    assert retimed.duration < 0.8 * scaled.duration
    assert retimed.report.velocity_ratio <= 1 and retimed.report.acceleration_ratio <= 1
    # ... but at 3.5 m/s even the time-optimal trajectory is slower than the demonstration:
    # it is kept as it is, and a note says so
    fastest = plan_trajectory(reference_throw(3.5, follow_s=0.2), cfg, method="retime")
    assert fastest.summary["time_scale"] == 1.0
    assert fastest.duration > fastest.summary["demonstrated_duration"]
    assert any("faster than the arm can follow" in n for n in fastest.notes)
    assert fastest.report.velocity_ratio <= 1 and fastest.report.acceleration_ratio <= 1


def _shifted(plan: CartesianPlan, scale: float = 1.0, offset=(0, 0, 0)) -> CartesianPlan:
    pos = plan.positions * scale + np.asarray(offset) * np.linspace(0, 1, len(plan))[:, None]
    return CartesianPlan(plan.times, pos, plan.orientations, plan.release, plan.target)


def _plan_through_joints(cfg: RobotConfig, q: np.ndarray) -> CartesianPlan:
    """The plan (mocap axes, relative to its start) whose placement is the TCP path FK(q)."""
    tcp = _tcp(cfg, q)
    start = cfg.start_pose()
    c = cfg.placement.rotation()
    pos = c.inv().apply(tcp[:, :3, 3] - start[:3, 3])
    rot = c.inv() * Rotation.from_matrix(tcp[:, :3, :3] @ start[:3, :3].T) * c
    n = len(q)
    return CartesianPlan(np.arange(n) / 100.0, pos, rot.as_quat(), np.zeros(n), None)


def _joint_sweep(cfg: RobotConfig, joint: int, through_deg: float) -> np.ndarray:
    """Joint path from the start: ``joint`` moves smoothly to ``through_deg`` and back."""
    q0 = cfg.start_joints()
    s = np.sin(np.linspace(0, np.pi, 101)) ** 2
    q = np.tile(q0, (len(s), 1))
    q[:, joint] = q0[joint] + s * (np.radians(through_deg) - q0[joint])
    return q


def test_plan_through_joints_round_trip():
    cfg = _cfg()
    q = _joint_sweep(cfg, 2, 110.0)
    traj = plan_trajectory(_plan_through_joints(cfg, q), cfg, method="exact")
    assert np.allclose(traj.waypoint_positions, q, atol=1e-8)


def test_refuses_unreachable_plan(plan_fast):
    with pytest.raises(PlanningError, match=r"waypoint \d+ \(t = .*out of reach: wrist centre"):
        plan_trajectory(_shifted(plan_fast, scale=1.5), _cfg())
    cfg = _cfg()
    cfg.workspace.max_reach_m = 2.0  # past the geometric reach there is no IK solution at all
    with pytest.raises(PlanningError, match=r"waypoint \d+ .*no IK solution"):
        plan_trajectory(_shifted(plan_fast, scale=3.0), cfg)


def test_refuses_plan_leaving_workspace(plan_fast):
    cfg = _cfg()
    cfg.workspace.max_xyz = (1.1, 1.1, 0.8)  # e.g. a ceiling (or shelf) 0.8 m above the base
    with pytest.raises(PlanningError, match=r"waypoint \d+.*leaves the workspace: tool z = 0\.8"):
        plan_trajectory(plan_fast, cfg)


def test_refuses_singular_plans(plan_fast):
    cfg = _cfg()
    # wrist: q5 passes 0 (axes 4 and 6 parallel) in the middle of the path
    with pytest.raises(PlanningError, match=r"waypoint \d+ .*wrist singularity \(\|sin q5\|"):
        plan_trajectory(_plan_through_joints(cfg, _joint_sweep(cfg, 4, 0.0)), cfg)
    # elbow: the arm stretches (q3 -> 0); the reach limit is lifted so the singularity check acts
    cfg.workspace.max_reach_m = 2.0
    with pytest.raises(PlanningError, match=r"waypoint \d+ .*elbow singularity \(\|sin q3\|"):
        plan_trajectory(_plan_through_joints(cfg, _joint_sweep(cfg, 2, 0.0)), cfg)
    # shoulder: the wrist centre swings over the base axis
    with pytest.raises(PlanningError, match=r"waypoint \d+ .*shoulder singularity"):
        plan_trajectory(_shifted(plan_fast, offset=(-0.3, -0.4, 0.0)), _cfg())
    # a start configuration at the wrist singularity is refused at waypoint 0
    cfg = _cfg()
    cfg.placement.start_joints_deg = (0.0, -60.0, 80.0, -105.0, 2.0, 0.0)
    with pytest.raises(PlanningError, match=r"waypoint 0 .*wrist singularity"):
        plan_trajectory(plan_fast, cfg)


def test_refuses_joint_limit(plan_fast):
    cfg = _cfg()
    upper = list(cfg.limits.position_upper_deg)
    upper[1] = -55.0  # shoulder lift may not rise above -55 deg (start is -60)
    cfg.limits.position_upper_deg = tuple(upper)
    with pytest.raises(PlanningError, match=r"breaks a joint limit: shoulder_lift_joint"):
        plan_trajectory(plan_fast, cfg)


def test_limit_breaking_trajectory_is_never_exported(exact_slow, tmp_path):
    tight = exact_slow.config.model_copy(deep=True)
    tight.limits.velocity_deg_s = (60.0,) * 6
    bad = type(exact_slow)(**{**exact_slow.__dict__, "config": tight})
    out = tmp_path / "bad.json"
    with pytest.raises(PlanningError, match="limit"):
        write_trajectory_json(bad, out)
    with pytest.raises(PlanningError):
        urscript(bad)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_config_toml(tmp_path):
    good = tmp_path / "robot.toml"
    good.write_text(
        "[tool]\noffset = [0.0, 0.0, 0.2]\n[release]\ntolerance_rad = 0.03\n"
        "[timing]\nmethod = 'exact'\n"
    )
    cfg = load_robot_config(good)
    assert cfg.tool.offset == (0.0, 0.0, 0.2) and cfg.release.tolerance_rad == 0.03
    assert cfg.timing.method == "exact"
    typo = tmp_path / "typo.toml"
    typo.write_text("[release]\ntolerence = 0.03\n")
    with pytest.raises(ConfigError, match="tolerence"):
        load_robot_config(typo)


def test_cli_plan(tmp_path, plan_slow):
    runner = CliRunner()
    csv = tmp_path / "plan.csv"
    write_plan_csv(plan_slow, csv)
    assert len(read_plan_csv(csv)) == len(plan_slow)
    out, script = tmp_path / "traj.json", tmp_path / "throw.script"
    toml = tmp_path / "robot.toml"
    toml.write_text(PAPER_TOML)
    res = runner.invoke(
        app,
        ["plan", str(csv), "--method", "exact", "--out", str(out), "--urscript", str(script)]
        + ["--config", str(toml)],
    )
    assert res.exit_code == 0, res.output
    assert "release" in res.output and "peak joint speed" in res.output
    assert json.loads(out.read_text())["timing"] == "exact" and "servoj(" in script.read_text()
    fast = tmp_path / "fast.csv"
    write_plan_csv(reference_throw(release_speed=2.5), fast)
    out2 = tmp_path / "fast.json"
    res = runner.invoke(app, ["plan", str(fast), "--method", "exact", "--out", str(out2)])
    assert res.exit_code == 1 and "--scale-to-fit" in res.output
    assert not out2.exists()
    res = runner.invoke(
        app, ["plan", str(fast), "--method", "exact", "--scale-to-fit", "--out", str(out2)]
    )
    assert res.exit_code == 0 and out2.exists()

"""MuJoCo throw simulation: kinematics equal ur5e.fk, ballistics equal closed-form / numerically
integrated models, tracking, weld + release trigger, TRAJ.json -> result end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from mimic.cli import app
from mimic.physics import GRAVITY, Bottle
from mimic.robot import ur5e
from mimic.robot_sim import (
    GripperSpec,
    SceneSpec,
    SimulationError,
    build_scene,
    load_trajectory,
    simulate_release,
    simulate_throw,
    trajectory_dict,
)

#: The gripper opens at the trigger step (tests of the trigger itself); delays have their tests.
NO_DELAY = GripperSpec(delay_s=0.0, jitter_s=0.0)
NO_DELAY_ARGS = ["--gripper-delay", "0", "--gripper-jitter", "0"]

TOOL = np.eye(4)
TOOL[:3, :3] = Rotation.from_euler("xyz", [10.0, -20.0, 30.0], degrees=True).as_matrix()
TOOL[:3, 3] = [0.01, -0.02, 0.18]

Q_A = np.array([0.0, -2.2, 1.6, -1.0, -np.pi / 2, 0.0])
Q_B = np.array([0.3, -1.0, 0.2, -1.3, -np.pi / 2, 0.4])


def min_jerk_throw(duration: float = 0.8, release_index: int = 40, **kw) -> dict:
    """A hand-made TRAJ.json dict: minimum-jerk swing Q_A -> Q_B sampled at 100 Hz."""
    t = np.linspace(0.0, duration, int(round(duration / 0.01)) + 1)
    s = t / duration
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    hd = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    hdd = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    dq = Q_B - Q_A
    return trajectory_dict(
        t,
        Q_A + np.outer(h, dq),
        np.outer(hd, dq),
        np.outer(hdd, dq),
        release_index=release_index,
        tool=kw.pop("tool", TOOL),
        **kw,
    )


def drag_landing(p0, v0, plane_z: float, k: float) -> tuple[np.ndarray, float]:
    """Reference: quadratic-drag flight integrated by scipy (rtol 1e-10) to the plane crossing."""

    def f(_t, y):
        v = y[3:]
        return np.concatenate([v, -k * np.linalg.norm(v) * v - [0.0, 0.0, GRAVITY]])

    def hit(_t, y):
        return y[2] - plane_z

    hit.terminal, hit.direction = True, -1
    sol = solve_ivp(f, (0, 20), np.concatenate([p0, v0]), events=hit, rtol=1e-10, atol=1e-12)
    return sol.y_events[0][0][:3], float(sol.t_events[0][0])


def test_mujoco_kinematics_equal_ur5e_fk():
    scene = build_scene(SceneSpec(tool=TOOL))
    rng = np.random.default_rng(0)
    for q in rng.uniform(-2 * np.pi, 2 * np.pi, size=(100, 6)):
        scene.set_arm(q)
        flange, tcp = ur5e.fk(q), ur5e.fk(q, TOOL)
        d = scene.data
        assert np.abs(d.site_xpos[scene.flange_site] - flange[:3, 3]).max() < 1e-6
        assert np.abs(d.site_xmat[scene.flange_site].reshape(3, 3) - flange[:3, :3]).max() < 1e-6
        assert np.abs(d.site_xpos[scene.tcp_site] - tcp[:3, 3]).max() < 1e-6
        assert np.abs(d.site_xmat[scene.tcp_site].reshape(3, 3) - tcp[:3, :3]).max() < 1e-6


def test_link_masses_and_centres_of_mass_are_the_published_ones():
    scene = build_scene()
    m, d = scene.model, scene.data
    q = np.array([0.4, -1.1, 0.9, -0.5, 1.2, -0.7])
    scene.set_arm(q)
    frames = ur5e.link_frames(q)[0]
    for i in range(6):
        body = m.body(f"link{i + 1}")
        assert m.body_mass[body.id] == pytest.approx(ur5e.LINK_MASSES[i])
        # the published CoM is given in DH frame i (distal end of link i)
        com_world = frames[i + 1] @ np.append(ur5e.LINK_COMS[i], 1.0)
        assert np.abs(d.xipos[body.id] - com_world[:3]).max() < 1e-9
        assert np.all(m.body_inertia[body.id] > 0)
    assert m.body_mass[scene.bottle_body] == pytest.approx(0.025)


def test_ballistic_release_without_drag_matches_closed_form():
    p0, v0 = np.array([0.4, 0.1, 0.6]), np.array([3.0, -0.5, 2.5])
    point, t = simulate_release(p0, v0, plane_z=-0.4, bottle=Bottle(drag=False))
    # z(t) = z0 + vz t - g t^2 / 2 = plane
    dz = p0[2] + 0.4
    t_ref = (v0[2] + np.sqrt(v0[2] ** 2 + 2 * GRAVITY * dz)) / GRAVITY
    assert t == pytest.approx(t_ref, abs=1e-5)
    # RK4 is exact for constant acceleration; the linear crossing interpolation is O(dt^2)
    assert np.linalg.norm(point[:2] - (p0[:2] + v0[:2] * t_ref)) < 1e-4
    assert point[2] == pytest.approx(-0.4)


def test_ballistic_release_with_drag_matches_integrated_quadratic_drag():
    bottle = Bottle()
    assert 6.0 <= bottle.terminal_speed <= 10.0
    p0, v0 = np.array([0.4, 0.1, 0.6]), np.array([4.0, -0.5, 3.0])
    point, t = simulate_release(p0, v0, plane_z=-0.4, bottle=bottle)
    ref, t_ref = drag_landing(p0, v0, -0.4, bottle.drag_k)
    # drag is applied as a force held over each 1 ms step: first-order, < 2 mm over ~2.5 m
    assert np.linalg.norm(point - ref) < 2e-3
    assert t == pytest.approx(t_ref, abs=2e-3)
    free, _ = simulate_release(p0, v0, plane_z=-0.4, bottle=Bottle(drag=False))
    assert np.linalg.norm(free[:2] - point[:2]) > 0.15  # drag really acts


def test_scene_bottle_is_the_physics_bottle():
    """The MuJoCo bottle's mass, size and gravity are those of :class:`mimic.physics.Bottle`."""
    bottle = Bottle(mass=0.03, diameter=0.08, length=0.2)
    scene = build_scene(SceneSpec(bottle=bottle))
    m = scene.model
    body = m.body("bottle")
    assert m.body_mass[body.id] == pytest.approx(bottle.mass)
    assert np.asarray(m.body_inertia[body.id]) == pytest.approx(bottle.inertia())
    assert m.geom_size[m.geom("bottle").id][:2] == pytest.approx([bottle.radius, bottle.length / 2])
    assert m.opt.gravity == pytest.approx([0.0, 0.0, -GRAVITY])


def test_bottle_reaches_terminal_speed():
    import mujoco  # after mimic.robot_sim, which picks the headless GL backend (MUJOCO_GL=egl)

    bottle = Bottle()
    scene = build_scene(SceneSpec(bottle=bottle, floor_z=-100.0))
    scene.place_bottle(np.array([0.0, 0.0, 50.0]), np.zeros(3))
    for _ in range(5000):  # 5 s of free fall
        scene.apply_drag()
        mujoco.mj_step(scene.model, scene.data)
    speed = np.linalg.norm(scene.bottle_velocity())
    assert speed == pytest.approx(bottle.terminal_speed, rel=0.01)


def test_tracking_a_smooth_trajectory_stays_close():
    result = simulate_throw(min_jerk_throw(release_index=None))
    assert not result.released and result.outcome == "not-released"
    assert max(result.tracking_max) < 2e-3
    assert max(result.tracking_rms) < 1e-3
    assert result.tcp_tracking_max < 2e-3
    assert result.torque_saturated_steps == 0
    assert result.sim_seconds == pytest.approx(0.8, abs=2e-3)


def test_weak_gains_track_worse():
    """The error measure is honest: a sluggish servo with saturating torques lags visibly."""
    from mimic.robot_sim import ControlSpec

    fast = simulate_throw(min_jerk_throw(duration=0.8, release_index=None))
    slow = simulate_throw(
        min_jerk_throw(duration=0.8, release_index=None),
        control=ControlSpec(bandwidth_hz=0.5),
        bottle=Bottle(),
    )
    assert max(slow.tracking_max) > 10 * max(fast.tracking_max)


def test_weld_holds_the_bottle_until_the_trigger_fires():
    traj = min_jerk_throw(release_index=40)
    result = simulate_throw(traj, target=[-0.9, -0.1, -0.3], record=True, gripper=NO_DELAY)
    h = result.history
    trigger = np.asarray(traj["release"]["positions"])
    within = np.all(np.abs(h["q"] - trigger) <= traj["release"]["tolerance"], axis=1)
    first = int(np.argmax(within))
    assert within.any() and result.released
    # released at the first step the simulated joint state is within tolerance on every joint
    assert result.release_time == pytest.approx(h["t"][first], abs=1e-9)
    assert h["held"][: first + 1].all() and not h["held"][first + 1 :].any()
    # the trigger fires before the arm reaches the release waypoint (tolerance reached early),
    # when the plan predicted it (to the 1 ms control step: tracking errors are tiny)
    assert 0.0 < traj["release"]["waypoint_time"] - result.release_time < 0.05
    assert result.release_time == pytest.approx(result.planned_release_time, abs=1.5e-3)
    # while held, the bottle sits in the gripper (a soft weld: measured ~0.03 mm here)
    gap = np.linalg.norm(h["bottle"] - h["tcp"], axis=1)
    assert gap[: first + 1].max() < 5e-4
    # after release it leaves the gripper
    assert gap[-1] > 0.1
    # and leaves with the tool's velocity (one 1 ms step later: gravity adds g dt ~ 0.01 m/s)
    dv = np.subtract(result.release_bottle_velocity, result.release_tool_velocity)
    assert np.linalg.norm(dv) < 0.02


def test_end_to_end_traj_json_to_result(tmp_path: Path):
    target = [-0.9, -0.1, -0.3]
    traj_path = tmp_path / "TRAJ.json"
    traj_path.write_text(json.dumps(min_jerk_throw(target=target)))
    out = tmp_path / "result.json"
    res = CliRunner().invoke(app, ["sim-throw", str(traj_path), "--out", str(out), *NO_DELAY_ARGS])
    assert res.exit_code == 0, res.output
    assert "landing point" in res.output and "miss" in res.output
    result = json.loads(out.read_text())
    assert result["format"] == "mimic-throw-result"
    assert result["outcome"] == "plane" and result["released"]
    assert result["target"] == target
    land = np.asarray(result["landing_point"])
    assert land[2] == pytest.approx(target[2])
    # the landing agrees with the drag model flown from the measured release state
    ref, _ = drag_landing(
        np.asarray(result["release_tool_position"]),
        np.asarray(result["release_bottle_velocity"]),
        target[2],
        result["bottle"]["drag_k"],
    )
    assert np.linalg.norm(land - ref) < 0.01
    miss = np.hypot(*(land[:2] - np.asarray(target[:2])))
    assert result["miss_distance"] == pytest.approx(miss)
    assert result["sim_seconds"] > 0 and result["wall_seconds"] > 0
    # --target overrides the trajectory's target
    res = CliRunner().invoke(
        app,
        ["sim-throw", str(traj_path), "--target", "-1.5", "0", "-0.3", "--out", str(out)]
        + NO_DELAY_ARGS,
    )
    assert res.exit_code == 0, res.output
    other = json.loads(out.read_text())
    assert other["target"] == [-1.5, 0.0, -0.3]
    assert other["landing_point"] == pytest.approx(result["landing_point"])


def test_tool_offset_comes_from_robot_config():
    traj = min_jerk_throw()
    tr = load_trajectory(traj)
    assert np.abs(tr.tool - TOOL).max() < 1e-9
    traj["robot_config"] = {"tool": {"offset": [0.0, 0.0, 0.25], "rpy_deg": [0.0, 0.0, 90.0]}}
    tool = load_trajectory(traj).tool
    assert tool[:3, 3] == pytest.approx([0.0, 0.0, 0.25])
    assert tool[:3, :3] @ [1.0, 0.0, 0.0] == pytest.approx([0.0, 1.0, 0.0])


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d.update(joint_names=list(reversed(d["joint_names"]))), "joint_names"),
        (lambda d: d["points"][3].update(time_from_start={"sec": 0, "nanosec": 0}), "increase"),
        (lambda d: d["points"][2].update(positions=[0.0] * 5), "6 positions"),
        (lambda d: d["release"].update(positions=[0.0, 1.0]), "release.positions"),
        (lambda d: d.pop("points"), "points"),
    ],
)
def test_bad_trajectories_are_refused_with_the_reason(tmp_path: Path, change, reason):
    traj = min_jerk_throw()
    change(traj)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(traj))
    with pytest.raises(SimulationError, match=reason) as info:
        simulate_throw(path)
    assert str(path) in str(info.value)
    res = CliRunner().invoke(app, ["sim-throw", str(path)])
    assert res.exit_code == 1 and "error:" in res.output


def test_video_is_written_or_refused_clearly(tmp_path: Path):
    out = tmp_path / "throw.mp4"
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        with pytest.raises(SimulationError, match="imageio"):
            simulate_throw(min_jerk_throw(), video=out)
        return
    try:
        result = simulate_throw(min_jerk_throw(), video=out, video_fps=10, video_size=(160, 120))
    except SimulationError as exc:  # a machine without EGL: the error says so
        assert "render" in str(exc)
        pytest.skip(f"no offscreen rendering here: {exc}")
    assert result.video == str(out) and out.is_file()
    frames = [f for f in imageio.get_reader(out, format="FFMPEG")]  # len() is inf
    assert len(frames) >= 8 and frames[0].shape == (120, 160, 3)
    assert not list(tmp_path.glob(".*partial*"))


def test_landing_on_the_floor_and_without_target():
    # a floor above the target plane: the bottle touches it before its centre reaches the plane
    hit_floor = simulate_throw(min_jerk_throw(), target=[-0.9, -0.1, 0.2], floor_z=0.3)
    assert hit_floor.outcome == "floor"
    assert hit_floor.landing_point[2] == pytest.approx(0.3 + 0.035, abs=0.1)
    # no target anywhere: the plane is z = 0, the landing is reported, the miss is not
    traj = min_jerk_throw()
    assert traj["target"] is None
    free = simulate_throw(traj)
    assert free.outcome == "plane" and free.landing_point[2] == 0.0
    assert free.miss_distance is None and free.target is None


@pytest.mark.parametrize("method", ["retime", "exact"])
def test_plan_csv_to_traj_json_to_simulated_landing(tmp_path: Path, method: str):
    """`mimic plan` -> TRAJ.json -> `mimic sim-throw`: the simulated throw does what it says."""
    from mimic.plan import write_plan_csv
    from mimic.robot import reference_throw

    plan_csv, traj_json, out = tmp_path / "plan.csv", tmp_path / "TRAJ.json", tmp_path / "r.json"
    write_plan_csv(reference_throw(), plan_csv)
    args = ["plan", str(plan_csv), "--method", method, "--out", str(traj_json)]
    res = CliRunner().invoke(app, args + (["--scale-to-fit"] if method == "exact" else []))
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(app, ["sim-throw", str(traj_json), "--out", str(out), *NO_DELAY_ARGS])
    assert res.exit_code == 0, res.output
    traj, result = json.loads(traj_json.read_text()), json.loads(out.read_text())
    planned = traj["release"]
    assert result["released"] and result["outcome"] == "plane"
    assert result["torque_saturated_steps"] == 0
    assert max(result["tracking_max"]) < 5e-3 and result["tcp_tracking_max"] < 3e-3
    # the gripper opens when the plan predicted, with the predicted tool velocity
    assert result["release_time"] == pytest.approx(planned["time"], abs=2e-3)
    v_sim, v_plan = (
        np.asarray(result["release_tool_velocity"]),
        np.asarray(planned["tool_velocity"]),
    )
    assert np.linalg.norm(v_sim - v_plan) < 0.02 * np.linalg.norm(v_plan) + 0.01
    # and the bottle lands where the drag model flown from the planned release state predicts
    ref, _ = drag_landing(
        np.asarray(planned["tool_position"]), v_plan, traj["target"][2], Bottle().drag_k
    )
    assert np.linalg.norm(np.asarray(result["landing_point"]) - ref) < 0.02
    assert result["target"] == traj["target"] and result["miss_distance"] is not None

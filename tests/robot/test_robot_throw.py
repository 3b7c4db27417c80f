"""Throw-aware execution (`mimic plan --method throw`): the velocity LPs against linprog, release
velocities against the demonstration simulator's ballistic solver, dense limit and clearance
checks, the gripper delay, and a trained policy's throw landing on its target in MuJoCo."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from typer.testing import CliRunner

from mimic.cli import app
from mimic.dataset import load_dataset
from mimic.errors import PlanningError
from mimic.mocap_sim.bottle import solve_release_velocity
from mimic.physics import Bottle
from mimic.robot import RobotConfig, plan_trajectory, ur5e, urscript
from mimic.robot.ballistics import fly_to_plane, release_velocity, required_speed
from mimic.robot.collision import capsule_segments, clearance_report, segment_distance
from mimic.robot.release_physics import DEFAULT_DRAG_K, dataset_physics, resolve_physics
from mimic.robot.throw import (
    max_speed_bound,
    max_speed_exact,
    max_speed_lp,
    min_ratio_velocity,
    runup_distance,
)
from mimic.robot_sim import GripperSpec, simulate_throw
from mimic.throw_physics import throw_physics
from tests.conftest import REPO
from tests.helpers.robot import check_every_limit_densely

RNG = np.random.default_rng(3)


def _random_states(n: int) -> np.ndarray:
    q = RNG.uniform(-np.pi, np.pi, (n, 6))
    q[:, 2] = RNG.uniform(0.3, 2.8, n) * RNG.choice([-1, 1], n)
    return q


def test_velocity_lps_match_linprog():
    cfg = RobotConfig()
    vmax = cfg.limits.velocity * RNG.uniform(0.5, 1.0, 6)
    for q in _random_states(12):
        jv = ur5e.jacobian(q, tool=cfg.tool.matrix())[:3]
        u = RNG.normal(size=3)
        u /= np.linalg.norm(u)
        # closed-form bound LP == linprog of the same LP
        assert max_speed_bound(jv, u, vmax) == pytest.approx(max_speed_lp(jv, u, vmax), rel=1e-7)
        # the exact speed along u never exceeds the bound, and is the reciprocal of the min-max
        # ratio LP (two different LPs agree: homogeneity)
        s_exact = max_speed_exact(jv, u, vmax)
        assert s_exact <= max_speed_bound(jv, u, vmax) + 1e-9
        qd, r = min_ratio_velocity(jv, u, vmax)
        assert r == pytest.approx(1 / s_exact, rel=1e-6)
        assert np.allclose(jv @ qd, u, atol=1e-8)
        assert np.all(np.abs(qd) <= r * vmax * (1 + 1e-6) + 1e-12)
        # independent check of the min-max optimum: no feasible qd has a smaller ratio
        res = linprog(
            np.r_[np.zeros(6), 1.0],
            A_ub=np.vstack(
                [np.column_stack([np.eye(6), -vmax]), np.column_stack([-np.eye(6), -vmax])]
            ),
            b_ub=np.zeros(12),
            A_eq=np.column_stack([jv, np.zeros(3)]),
            b_eq=u,
            bounds=[(None, None)] * 6 + [(0, None)],
            method="highs-ipm",
        )
        assert res.x[6] == pytest.approx(r, rel=1e-6)


def test_release_velocity_matches_the_ballistic_solver():
    """Batched RK4 secant shooting == the session simulator's solve_ivp + brentq solver."""
    bottle = Bottle()
    k = bottle.drag_k
    p0s = np.array([[0.1, -0.2, 0.6], [-0.05, 0.1, 0.9], [0.3, -0.3, 0.4]])
    target = np.array([1.5, -0.1, -0.7])
    for p0 in p0s:
        for elev in (12.0, 30.0, 55.0):
            e = np.radians(elev)
            v = release_velocity(p0, target, e, k)
            ref = solve_release_velocity(p0, target, e, bottle, target[2])
            assert np.linalg.norm(v - ref) < 1e-5 * np.linalg.norm(ref)
            # and the flight from it lands on the target (fine step)
            land, _ = fly_to_plane(np.r_[p0, v][None], k, target[2], h=2e-4)
            assert np.linalg.norm(land[0, :2] - target[:2]) < 1e-4
    # the coarse search step keeps the speed within 1e-4 relative
    s = required_speed(p0s, target, np.radians([20.0, 20.0, 20.0]), k, h=0.004)
    for p0, si in zip(p0s, s, strict=True):
        ref = solve_release_velocity(p0, target, np.radians(20.0), bottle, target[2])
        assert abs(si - np.linalg.norm(ref)) < 1e-4 * si
    # no drag: the closed-form parabola
    v0 = release_velocity(p0s[0], target, np.radians(30.0), 0.0)
    d = np.hypot(*(target[:2] - p0s[0][:2]))
    h = p0s[0][2] - target[2]
    e = np.radians(30.0)
    closed = np.sqrt(9.81 * d**2 / (2 * np.cos(e) ** 2 * (d * np.tan(e) + h)))
    assert np.linalg.norm(v0) == pytest.approx(closed, rel=1e-6)


def test_segment_distance_against_brute_force():
    a0, a1, b0, b1 = (RNG.normal(size=(200, 3)) for _ in range(4))
    a1[:5] = a0[:5]  # degenerate (point) segments
    d = segment_distance(a0, a1, b0, b1)
    s = np.linspace(0, 1, 401)
    pa = a0[:, None] + s[None, :, None] * (a1 - a0)[:, None]
    pb = b0[:, None] + s[None, :, None] * (b1 - b0)[:, None]
    brute = np.linalg.norm(pa[:, :, None] - pb[:, None, :], axis=-1).min(axis=(1, 2))
    assert np.all(d <= brute + 1e-12) and np.all(brute - d < 5e-3)


def test_capsules_follow_the_kinematics():
    cfg = RobotConfig()
    q = _random_states(5)
    seg = capsule_segments(q, cfg)
    tcp = ur5e.fk(q, tool=cfg.tool.matrix())[:, :3, 3]
    assert np.allclose(seg["bottle"].mean(axis=1), tcp, atol=1e-12)
    assert np.allclose(seg["wrist 3"][:, 1], ur5e.fk(q)[:, :3, 3], atol=1e-12)
    # an arm folded onto itself collides; the home pose (pointing up) does not
    folded = np.array([[0.0, -1.2, 2.9, 2.9, 1.5, 0.0]])
    assert clearance_report(np.zeros(1), folded, np.zeros((1, 6)), cfg).self_distance < 0
    home = np.asarray(ur5e.HOME)[None]
    rep = clearance_report(np.zeros(1), home, np.zeros((1, 6)), cfg)
    assert rep.self_distance > 0.05 and rep.table > 0.1


def test_runup_distance_is_what_ruckig_needs():
    from mimic.robot.throw import _ruckig

    cfg = RobotConfig()
    qd = np.array([1.5, -2.0, 2.5, 0.5, -0.2, 0.0])
    d = runup_distance(qd, cfg)
    e = qd / np.linalg.norm(qd)
    q1 = np.zeros(6)
    run = _ruckig(q1 - d * 1.0005 * e, np.zeros(6), np.zeros(6), cfg, q1, qd, phase=True)
    t = np.linspace(0, run.duration, 200)
    pos = np.array([run.at_time(x)[0] for x in t])
    # phase synchronization asked: close to a straight line in joint space (ruckig may fall
    # back to time synchronization, bulging ~0.01-0.03 rad here), ending at (q1, qd); the dense
    # checks run on the real trajectory, the release search only screens the straight line
    off_line = (pos - q1) - np.outer((pos - q1) @ e, e)
    assert np.abs(off_line).max() < 0.05
    assert np.allclose(run.at_time(run.duration)[1], qd, atol=1e-9)


def test_line_profiles_are_time_optimal_and_within_limits():
    """The closed-form jerk-limited lines take ruckig's time-optimal durations (an independent
    solver), stay on the straight line and keep speed, acceleration and jerk limits."""
    from ruckig import Result

    from mimic.robot.line_profile import rest_to_rest, through
    from mimic.robot.throw import _ruckig

    cfg = RobotConfig()
    lim = cfg.limits
    for k in range(6):
        q0, q1 = RNG.uniform(-2, 2, 6), RNG.uniform(-2, 2, 6)
        q1[k % 6] = q0[k % 6]  # one joint idle
        if k == 5:
            q1 = q0 + 0.01 * RNG.normal(size=6)  # too short to reach the acceleration limit
        move = rest_to_rest(q0, q1, lim.velocity, lim.acceleration, cfg.throw.jerk)
        ref = _ruckig(q0, np.zeros(6), np.zeros(6), cfg, q1, np.zeros(6), phase=True)
        assert move.duration == pytest.approx(ref.duration, rel=2e-3, abs=1e-4)
        qd = RNG.uniform(-2.5, 2.5, 6)
        line, t_rel = through(q1, qd, lim.acceleration, cfg.throw.jerk)
        up = _ruckig(line(np.array([0.0]))[0], np.zeros(6), np.zeros(6), cfg, q1, qd, phase=True)
        assert t_rel == pytest.approx(up.duration, rel=2e-3, abs=1e-4)
        assert np.allclose(line(np.array([t_rel]))[0], q1, atol=1e-9)
        assert np.allclose(line(np.array([t_rel]), 1)[0], qd, atol=1e-9)
        assert np.allclose(line(np.array([t_rel]), 2)[0], 0, atol=1e-9)
        for mot in (move, line):
            t = np.linspace(0, mot.duration, 4001)
            q, v, a, j = (mot(t, o) for o in range(4))
            assert np.allclose(q[-1], q1 if mot is move else q[-1]) and np.allclose(v[-1], 0)
            assert np.all(np.abs(v) <= lim.velocity * (1 + 1e-9))
            assert np.all(np.abs(a) <= lim.acceleration * (1 + 1e-9))
            assert np.all(np.abs(j) <= cfg.throw.jerk * (1 + 1e-9))
            fd = np.diff(a, axis=0) / np.diff(t)[:, None]
            assert np.all(np.abs(fd) <= cfg.throw.jerk * (1 + 1e-6))
            off = (q - q[0]) - np.outer((q - q[0]) @ mot.e, mot.e) / (mot.e @ mot.e)
            assert np.abs(off).max() < 1e-9  # exactly straight
    assert Result.Finished is not None


@pytest.fixture(scope="module")
def session(throw_session) -> Path:
    """The small pre-processed compact session of conftest (12 demonstrations)."""
    return throw_session


@pytest.fixture(scope="module")
def demo_throw(session):
    """A throw planned for one demonstration's own plan with the dataset's physics."""
    from mimic.dataset import load_dataset
    from mimic.plan import plan_from_features

    ds = load_dataset(session)
    for d in ds.kept():
        plan = plan_from_features(ds.sequence(d.id))
        try:
            return plan, plan_trajectory(plan, RobotConfig(), method="throw", dataset=session)
        except PlanningError:
            continue
    pytest.fail("no demonstration of the session could be planned")


def test_dataset_physics(session):
    phys = dataset_physics(session)
    k, off = phys.drag_k, phys.object_offset
    assert k == pytest.approx(Bottle().drag_k, rel=0.05)
    if off is not None:  # pre-processing records the tool-to-object offset
        assert off.shape == (3,) and np.linalg.norm(off) < 0.2


def test_planner_flies_the_metrics_physics(session):
    """One ThrowPhysics: the planner's k and offset are those the metrics fly (the training
    demos' medians), each replaced by a given or configured value, gravity the robot's."""
    metrics = throw_physics(load_dataset(session))
    planner = resolve_physics(RobotConfig(), source=session)
    assert planner.drag_k == metrics.drag_k and planner.drag_measured
    assert "dataset median" in planner.drag_source
    assert planner.gravity == RobotConfig().throw.gravity
    given = resolve_physics(RobotConfig(), drag_k=0.3, object_offset=np.zeros(3), source=session)
    assert (given.drag_k, given.drag_source, given.offset_source) == (0.3, "given", "given")
    cfg = RobotConfig.model_validate({"throw": {"drag_k": 0.2}})
    assert resolve_physics(cfg, source=session).drag_source == "robot config throw.drag_k"
    bare = resolve_physics(RobotConfig())
    assert (bare.drag_k, bare.object_offset) == (DEFAULT_DRAG_K, None)


def test_throw_plan_keeps_every_limit_densely(demo_throw):
    plan, traj = demo_throw
    check_every_limit_densely(traj)
    script = urscript(traj)
    assert "get_actual_joint_positions()" in script


def test_dense_check_fails_on_a_broken_limit(demo_throw):
    """The dense check can fail: the same trajectory against tighter limits does."""
    _, traj = demo_throw
    for update in (
        {"limits": {"velocity_deg_s": [100.0] * 6}},
        {"limits": {"acceleration_deg_s2": [150.0] * 6}},
        {"throw": {"jerk_deg_s3": [1000.0] * 6}},
        {"collision": {"table_z": 0.5}},
        {"collision": {"self_clearance_m": 0.5}},
        {"limits": {"tool_speed": 1.0}},
    ):
        tight = traj.config.model_copy(deep=True)
        for section, values in update.items():
            setattr(tight, section, getattr(tight, section).model_copy(update=values))
        traj.config, saved = tight, traj.config
        try:
            with pytest.raises(AssertionError):
                check_every_limit_densely(traj)
        finally:
            traj.config = saved


DATA = REPO / "tests" / "data" / "throws"
#: The mimic demo dataset's physics (tests/data/throws/README.md).
DEMO_K = 0.1698
DEMO_OFFSET = np.array([0.0250, 0.0, -0.0600])


@pytest.mark.parametrize("name", ["demo-target-1", "demo-target-2", "readme-target"])
def test_previously_refused_targets_plan_and_land(name, tmp_path):
    """Plans the release search near the human's release refused (the demo's table and
    self-collision refusals, the README's chain target) plan within every limit and land."""
    from mimic.plan import read_plan_csv
    from mimic.robot import write_trajectory_json

    plan = read_plan_csv(DATA / f"{name}.csv")
    traj = plan_trajectory(
        plan, RobotConfig(), method="throw", drag_k=DEMO_K, object_offset=DEMO_OFFSET
    )
    check_every_limit_densely(traj)
    path = tmp_path / "traj.json"
    write_trajectory_json(traj, path)
    res = simulate_throw(path, gripper=GripperSpec(delay_s=0.03, jitter_s=0.0))
    assert res.released and res.outcome == "plane" and res.torque_saturated_steps == 0
    assert res.miss_distance < 0.015


def test_out_of_reach_refusal_says_how_far(demo_throw):
    plan, _ = demo_throw
    far = np.asarray(plan.target, dtype=np.float64) + np.array([-6.0, 0.0, 0.0])  # mocap -x
    moved = type(plan)(plan.times, plan.positions, plan.orientations, plan.release, far)
    with pytest.raises(PlanningError, match=r"out of reach.* m too far.*mimic place"):
        plan_trajectory(moved, RobotConfig(), method="throw")


def test_run_finds_its_dataset_from_any_folder(session, tiny_gru_run, tmp_path, monkeypatch):
    """run.json names the dataset absolutely and from the run folder; an older run.json (a path
    relative to the training's working folder) is found under the folders above the run."""
    import shutil

    from mimic.dataset import run_dataset_path
    from mimic.errors import DatasetError

    monkeypatch.chdir(tmp_path)
    assert run_dataset_path(tiny_gru_run).resolve() == session.resolve()
    k = dataset_physics(tiny_gru_run).drag_k
    assert k == pytest.approx(Bottle().drag_k, rel=0.05)
    # a project folder moved elsewhere: old style, relative to the folder training ran in
    proj = tmp_path / "moved"
    shutil.copytree(session, proj / "data" / "ds")
    shutil.copytree(tiny_gru_run, proj / "runs" / "gru")
    meta_file = proj / "runs" / "gru" / "run.json"
    meta = json.loads(meta_file.read_text())
    meta.pop("dataset_path_from_run", None)
    meta["dataset_path"] = "data/ds"
    meta_file.write_text(json.dumps(meta))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert run_dataset_path(proj / "runs" / "gru").resolve() == (proj / "data" / "ds").resolve()
    # the CLI: plan --dataset RUN from another folder (and throw is the default method)
    csv = DATA / "readme-target.csv"
    res = CliRunner().invoke(
        app, ["plan", str(csv), "--dataset", str(proj / "runs" / "gru"), "--out", "t.json"]
    )
    assert res.exit_code == 0, res.output
    assert json.loads((elsewhere / "t.json").read_text())["timing"] == "throw"
    # a dataset with another id is not taken for the run's
    meta["dataset_id"] = "something-else"
    meta_file.write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="none of"):
        run_dataset_path(proj / "runs" / "gru")


def test_paper_methods_print_their_predicted_miss(tmp_path):
    csv = DATA / "readme-target.csv"
    res = CliRunner().invoke(
        app, ["plan", str(csv), "--method", "retime", "--out", str(tmp_path / "t.json")]
    )
    assert res.exit_code == 0, res.output
    assert "predicted miss" in res.output
    s = json.loads((tmp_path / "t.json").read_text())["summary"]
    assert s["predicted_miss"] > 0.3  # the paper's timing lands far short


def test_throw_lands_on_target_in_mujoco(demo_throw, tmp_path):
    from mimic.robot import write_trajectory_json

    _, traj = demo_throw
    path = tmp_path / "traj.json"
    write_trajectory_json(traj, path)
    exact = simulate_throw(path, gripper=GripperSpec(delay_s=0.03, jitter_s=0.0))
    assert exact.released and exact.outcome == "plane" and exact.torque_saturated_steps == 0
    assert exact.miss_distance < 0.01
    assert exact.release_time == pytest.approx(traj.release.open_time, abs=2e-3)
    # uncompensated: the same delay with a trigger that does not expect it lands elsewhere
    late = simulate_throw(path, gripper=GripperSpec(delay_s=0.06, jitter_s=0.0))
    assert late.miss_distance > 2 * exact.miss_distance
    # with jitter (5 ms std), each seed its own delay; within a few cm
    misses = [
        simulate_throw(path, gripper=GripperSpec(0.03, 0.005, seed=s)).miss_distance
        for s in range(3)
    ]
    assert np.median(misses) < 0.04


def test_trained_policy_throw_lands_on_target(session, tiny_gru_run, tmp_path):
    """End to end: a (tiny) GRU's rollout to a new target -> plan --method throw with the
    run's dataset -> MuJoCo: lands within 1.5 cm (no jitter; compensated 30 ms delay)."""
    from mimic.end_to_end.demo import new_targets
    from mimic.plan import plan_from_features, write_plan_csv
    from mimic.policies import load

    run = tiny_gru_run
    policy = load(run)
    from mimic.dataset import load_dataset

    ds = load_dataset(session)
    steps = max(len(x) for x in ds.sequences("train")) - 1
    planned = None
    for target in new_targets(ds, 4, seed=1):
        feats = policy.rollout(policy.initial_features(target[None]), steps)[0]
        csv = tmp_path / "plan.csv"
        write_plan_csv(plan_from_features(feats), csv)
        out = tmp_path / "traj.json"
        res = CliRunner().invoke(
            app, ["plan", str(csv), "--method", "throw", "--dataset", str(run), "--out", str(out)]
        )
        if res.exit_code == 0:
            planned = out
            break
        assert "throw" in res.output or "release" in res.output  # refused, naming why
    assert planned is not None, "no rollout could be planned"
    traj = json.loads(planned.read_text())
    assert "dataset median" in traj["summary"]["drag_source"]
    result = tmp_path / "r.json"
    res = CliRunner().invoke(
        app, ["sim-throw", str(planned), "--gripper-jitter", "0", "--out", str(result)]
    )
    assert res.exit_code == 0, res.output
    r = json.loads(result.read_text())
    assert r["released"] and r["miss_distance"] < 0.015


def test_refusals_name_the_reason(demo_throw):
    plan, _ = demo_throw
    no_target = type(plan)(plan.times, plan.positions, plan.orientations, plan.release, None)
    with pytest.raises(PlanningError, match="target"):
        plan_trajectory(no_target, RobotConfig(), method="throw")
    never = type(plan)(
        plan.times, plan.positions, plan.orientations, np.zeros(len(plan)), plan.target
    )
    with pytest.raises(PlanningError, match="never exceeds"):
        plan_trajectory(never, RobotConfig(), method="throw")
    slow = RobotConfig.model_validate({"limits": {"velocity_deg_s": [40.0] * 6}})
    with pytest.raises(PlanningError, match="speed limit"):
        plan_trajectory(plan, slow, method="throw")


def test_placement_search_brings_far_targets_into_reach(session, demo_throw):
    """mimic place: the base offset moves the targets in the base frame as place_plan does; from
    a base put 1.5 m too far back, the search finds a placement that covers the session again
    (and the full planner plans a target there); the default placement is kept when it covers
    everything already."""
    from mimic.robot.placement import place_plan
    from mimic.robot.siting import propose_placement, targets_in_base

    plan, _ = demo_throw
    far = RobotConfig.model_validate({"placement": {"base_offset_m": [1.5, 0.0, 0.0]}})
    placed = place_plan(plan, far)
    assert np.allclose(targets_in_base(np.asarray(plan.target)[None], far)[0], placed.target)
    assert placed.target[0] == pytest.approx(place_plan(plan, RobotConfig()).target[0] + 1.5)
    res = propose_placement(session, far, n_targets=6, check=False)
    assert res.default_reach_share < 0.5 and res.reach_share == 1.0
    assert res.base_offset_m[0] < 1.0  # moved back toward the targets (mocap -x)
    toml_text = res.toml(far)
    assert "[placement]" in toml_text and "base_offset_m" in toml_text
    import tomllib

    chosen = RobotConfig.model_validate(tomllib.loads(toml_text))
    traj = plan_trajectory(plan, chosen, method="throw", dataset=session)
    assert traj.timing == "throw"
    stay = propose_placement(session, RobotConfig(), n_targets=6, check=False)
    assert stay.base_offset_m == (0.0, 0.0, 0.0) and stay.reach_share == 1.0

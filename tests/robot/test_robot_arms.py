"""The arm as a value (mimic.robot.arms): the UR e-Series against their published geometry, IK
and Jacobian per model, ``[robot] arm`` in robot.toml, the MuJoCo scene built from the arm, and a
UR10e throw planned and landed."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.robot import RobotConfig
from mimic.robot.arms import ARMS, UR5E, get_arm

RNG = np.random.default_rng(11)

#: Universal Robots' published DH tables (a2, a3, d1, d4, d5, d6; m) and joint speed limits
#: (deg/s): typed here independently of mimic.robot.arms.
PUBLISHED = {
    "ur3e": (
        (-0.24355, -0.2132, 0.15185, 0.13105, 0.08535, 0.0921),
        (180, 180, 180, 360, 360, 360),
    ),
    "ur5e": ((-0.425, -0.3922, 0.1625, 0.1333, 0.0997, 0.0996), (180,) * 6),
    "ur10e": (
        (-0.6127, -0.57155, 0.1807, 0.17415, 0.11985, 0.11655),
        (120, 120, 180, 180, 180, 180),
    ),
    "ur16e": ((-0.4784, -0.36, 0.1807, 0.17415, 0.11985, 0.11655), (120, 120, 180, 180, 180, 180)),
}


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_forward_kinematics_matches_the_published_geometry(name):
    """At zero the UR arm lies stretched along -x: flange at (a2 + a3, -(d4 + d6), d1 - d5),
    pointing along -y; at the driver's home (0, -90, 0, -90, 0, 0) deg it stands straight up:
    (0, -(d4 + d6), d1 - a2 - a3 + d5)."""
    (a2, a3, d1, d4, d5, d6), speeds = PUBLISHED[name]
    arm = get_arm(name)
    zero = arm.fk(np.zeros(6))
    assert np.allclose(zero[:3, 3], [a2 + a3, -(d4 + d6), d1 - d5], atol=1e-12)
    assert np.allclose(zero[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)  # tool axis
    home = arm.fk(np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]))
    assert np.allclose(home[:3, 3], [0.0, -(d4 + d6), d1 - a2 - a3 + d5], atol=1e-12)
    assert arm.speed_limit_deg_s == tuple(float(s) for s in speeds)
    assert len(arm.joint_names) == arm.dof == 6


@pytest.mark.parametrize("name", sorted(ARMS))
def test_ik_and_jacobian_of_every_arm(name):
    arm = get_arm(name)
    q = RNG.uniform(-np.pi, np.pi, (200, 6))
    poses = arm.fk(q)
    sols, valid = arm.ik_all(poses)
    assert valid.any(axis=1).mean() > 0.99
    err = np.linalg.norm(
        arm.fk(sols[valid])[:, :3, 3] - np.repeat(poses, 8, 0)[valid.ravel(), :3, 3], axis=1
    )
    assert err.max() < 1e-6
    # one of the branches is the configuration itself
    d = np.abs(((sols - q[:, None] + np.pi) % (2 * np.pi)) - np.pi).max(axis=2)
    assert (np.where(valid, d, np.inf).min(axis=1) < 1e-6).mean() > 0.99
    # Jacobian against finite differences of FK
    jac = arm.jacobian(q[:5])
    h = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        fd = (arm.fk(q[:5] + dq)[:, :3, 3] - arm.fk(q[:5] - dq)[:, :3, 3]) / (2 * h)
        assert np.allclose(jac[:, :3, j], fd, atol=1e-7)
    # a different arm is a different robot
    if name != "ur5e":
        assert not np.allclose(arm.fk(q[:3]), UR5E.fk(q[:3]))


def test_robot_toml_arm_sizes_the_limits():
    cfg = RobotConfig.model_validate({"robot": {"arm": "ur10e"}})
    assert cfg.arm().name == "ur10e"
    assert cfg.limits.velocity_deg_s == (120.0, 120.0, 180.0, 180.0, 180.0, 180.0)
    assert cfg.workspace.max_reach_m == pytest.approx(0.991 * (0.6127 + 0.57155))
    own = RobotConfig.model_validate(
        {"robot": {"arm": "ur10e"}, "limits": {"velocity_deg_s": [90.0] * 6}}
    )
    assert own.limits.velocity_deg_s == (90.0,) * 6  # a key the file sets wins
    assert RobotConfig().arm() is UR5E and RobotConfig().limits.velocity_deg_s == (180.0,) * 6
    from mimic.errors import ConfigError
    from mimic.robot import load_robot_config

    with pytest.raises((ConfigError, ValueError)):
        RobotConfig.model_validate({"robot": {"arm": "ur7e"}})
    assert load_robot_config is not None


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mujoco_scene_is_built_from_the_arm(name):
    import mujoco

    from mimic.robot_sim.scene import SceneSpec, build_scene

    arm = get_arm(name)
    scene = build_scene(SceneSpec(arm=name))
    masses = [scene.model.body(f"link{i + 1}").mass[0] for i in range(6)]
    assert np.allclose(masses, arm.link_masses)
    assert np.allclose(scene.model.actuator_ctrlrange[:, 1], arm.rated_torque)
    for _ in range(5):
        q = RNG.uniform(-np.pi, np.pi, 6)
        scene.set_arm(q)
        mujoco.mj_forward(scene.model, scene.data)
        flange = scene.data.site_xpos[scene.model.site("flange").id]
        assert np.allclose(flange, arm.fk(q)[:3, 3], atol=1e-9)


def test_ur10e_throw_plans_and_lands(throw_session, tmp_path):
    """The same chain on a UR10e: its start pose, limits and capsules; the TRAJ.json names the
    arm and MuJoCo throws it with the UR10e's own model."""
    import json

    from mimic.dataset import load_dataset
    from mimic.plan import plan_from_features
    from mimic.robot import plan_trajectory, write_trajectory_json
    from mimic.robot_sim import GripperSpec, simulate_throw

    ds = load_dataset(throw_session)
    plan = plan_from_features(ds.sequence(ds.kept()[0].id))
    cfg = RobotConfig.model_validate({"robot": {"arm": "ur10e"}})
    traj = plan_trajectory(plan, cfg, method="throw", dataset=throw_session)
    from tests.helpers.robot import check_every_limit_densely

    check_every_limit_densely(traj)
    path = tmp_path / "t.json"
    write_trajectory_json(traj, path)
    assert json.loads(path.read_text())["robot_config"]["robot"]["arm"] == "ur10e"
    res = simulate_throw(path, gripper=GripperSpec(0.03, 0.0))
    assert res.released and res.outcome == "plane" and res.torque_saturated_steps == 0
    assert res.miss_distance < 0.015

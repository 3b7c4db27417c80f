"""Helpers shared by the robot tests: every limit of a planned throw checked on an independent
dense grid."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.robot.collision import clearance_report


def check_every_limit_densely(traj) -> None:
    """Every limit of a planned throw on an independent 5 kHz grid: joint positions, speeds,
    accelerations, jerk (on the jerk-limited wind-up, run-up and braking), table, self-collision,
    tool speed; the release state and the trigger."""
    cfg = traj.config
    s = traj.summary
    assert traj.timing == "throw"
    t = np.linspace(0, traj.duration, int(traj.duration * 5000) + 1)  # 5 kHz, independent grid
    q, qd, qdd = traj.sample(t), traj.sample(t, 1), traj.sample(t, 2)
    assert np.all(q >= cfg.limits.lower) and np.all(q <= cfg.limits.upper)
    assert np.all(np.abs(qd) <= cfg.limits.velocity * (1 + 1e-6))
    assert np.all(np.abs(qdd) <= cfg.limits.acceleration * (1 + 1e-6))
    # finite differences agree with the reported derivatives (no hidden jumps)
    fd = np.diff(q, axis=0) / np.diff(t)[:, None]
    assert np.abs(fd - 0.5 * (qd[1:] + qd[:-1])).max() < 1e-3
    # after the backswing (TOPP-RA: piecewise-constant acceleration) the acceleration is
    # continuous and its finite differences (the jerk) keep the jerk limits
    after = t[:-1] >= s["approach_duration"] + 1e-6
    fdd = np.diff(qd, axis=0) / np.diff(t)[:, None]
    kink = cfg.throw.jerk.max() * (t[1] - t[0]) / 2  # where the jerk changes sign in a step
    assert np.abs(fdd - 0.5 * (qdd[1:] + qdd[:-1]))[after].max() < kink
    jerk = np.abs(np.diff(qdd, axis=0) / np.diff(t)[:, None])[after]
    assert np.all(jerk <= cfg.throw.jerk * (1 + 1e-6))
    rep = clearance_report(t, q, qd, cfg)
    assert rep.table >= cfg.collision.table_clearance_m - 1e-9
    assert rep.self_distance >= cfg.collision.self_clearance_m - 1e-9
    assert rep.tool_speed <= cfg.limits.tool_speed
    # starts where the plan starts, ends at rest, release velocity within the speed margin
    assert np.allclose(q[0], traj.waypoint_positions[0])
    assert np.allclose(qd[-1], 0, atol=1e-9)
    assert s["release_joint_speed_ratio"] <= 1 - cfg.throw.speed_margin + 1e-6
    # the planned release state lands on the target in the drag model
    assert np.hypot(*(np.asarray(s["predicted_landing"])[:2] - traj.target[:2])) < 2e-3
    # the trigger fires gripper_delay before the release; tool velocity is J qd at release
    r = traj.release
    assert r.open_time == pytest.approx(r.time + cfg.throw.gripper_delay_s, abs=1e-3)
    inside = np.all(np.abs(q - r.positions) <= r.tolerance, axis=1)
    assert t[np.argmax(inside)] == pytest.approx(r.time, abs=1e-3)

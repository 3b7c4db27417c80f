"""The arm's own limits bound every exported program (issue 21, item 3).

A robot config may lower the limits the planner and the URScript work with, never raise them
past the configured arm's (``mimic.robot.limits``); the catalogue (``tests/cli/bad_inputs/``,
``plan-*`` and ``sim-throw-stored-limits-raised``) checks the command line, these the library:
the check at validation, again at export, and the movej arguments actually written.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import ConfigError
from mimic.robot import (
    RobotConfig,
    load_robot_config,
    plan_trajectory,
    reference_throw,
    write_trajectory_json,
    write_urscript,
)
from mimic.robot.arms import ARMS
from mimic.robot.limits import arm_limit_problems, controller_problems

#: The joint accelerations the paper's timing methods fit the slow reference throw with.
PAPER_ACCEL = [800.0, 800.0, 800.0, 1000.0, 1000.0, 1000.0]


@pytest.fixture(scope="module")
def slow_traj():
    """A checked exact-timing trajectory of the slow reference throw (UR5e, lowered speeds)."""
    cfg = RobotConfig.model_validate(
        {"limits": {"acceleration_deg_s2": PAPER_ACCEL, "velocity_deg_s": [150.0] * 6}}
    )
    plan = reference_throw(release_speed=1.2, backswing_s=0.75, follow_s=0.4)
    return plan_trajectory(plan, cfg, method="exact")


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_every_arm_defaults_are_within_the_arm(arm: str) -> None:
    cfg = RobotConfig.model_validate({"robot": {"arm": arm}})
    assert arm_limit_problems(cfg.limits, cfg.arm()) == []
    assert controller_problems(cfg.controller, cfg.arm()) == []


def test_lowered_limits_load_and_raised_ones_name_key_value_and_datasheet(tmp_path: Path) -> None:
    low = tmp_path / "low.toml"
    low.write_text("[limits]\nvelocity_deg_s = [90, 90, 90, 90, 90, 90]\ntool_speed = 2.0\n")
    assert load_robot_config(low).limits.velocity_deg_s == (90.0,) * 6
    high = tmp_path / "robot.toml"
    high.write_text("[limits]\nvelocity_deg_s = [180, 180, 180, 180, 180, 200]\n")
    with pytest.raises(ConfigError) as err:
        load_robot_config(high)
    line = str(err.value)
    assert str(high) in line and "limits.velocity_deg_s[5] (wrist_3_joint) = 200 deg/s" in line
    assert "UR5e's datasheet 180 deg/s" in line and "\n" not in line


def test_a_config_raised_after_validation_is_not_exported(slow_traj, tmp_path: Path) -> None:
    """Assignment skips pydantic's validation: the export checks again, and writes nothing."""
    raised = slow_traj.config.model_copy(deep=True)
    raised.controller.approach_acceleration_rad_s2 = 1000.0
    bad = type(slow_traj)(**{**slow_traj.__dict__, "config": raised})
    with pytest.raises(ConfigError, match=r"approach_acceleration_rad_s2 = 1000 rad/s\^2"):
        write_urscript(bad, tmp_path / "t.script")
    raised.controller.approach_acceleration_rad_s2 = 0.8
    raised.limits.position_upper_deg = (1200.0, 360.0, 180.0, 360.0, 360.0, 360.0)
    with pytest.raises(ConfigError, match=r"position_upper_deg\[0\].*1200 deg.*datasheet 360"):
        write_trajectory_json(bad, tmp_path / "t.json")
    assert list(tmp_path.iterdir()) == []


def test_the_movej_and_stopj_arguments_written_stay_within_the_limits(
    slow_traj, tmp_path: Path
) -> None:
    """The approach movej never asks more than the (lowered) limits, whatever the controller
    keys say; servoj's period is the controller's, at most one 500 Hz cycle shorter."""
    cfg = slow_traj.config.model_copy(deep=True)
    cfg.controller.approach_speed_rad_s = 3.0  # within the UR5e's 3.14 rad/s, above 150 deg/s
    cfg.controller.approach_acceleration_rad_s2 = 30.0  # above the 800 deg/s^2 = 14 rad/s^2
    traj = type(slow_traj)(**{**slow_traj.__dict__, "config": cfg})
    out = tmp_path / "t.script"
    write_urscript(traj, out)
    text = out.read_text()
    a, v = map(float, re.search(r"movej\(\[[^]]*\], a=([\d.e+-]+), v=([\d.e+-]+)\)", text).groups())
    assert v == pytest.approx(np.deg2rad(150.0), rel=1e-5)
    assert a == pytest.approx(np.deg2rad(800.0), rel=1e-5)
    stop = float(re.search(r"stopj\(([\d.e+-]+)\)", text).group(1))
    assert stop <= np.deg2rad(ARMS["ur5e"].acceleration_limit_deg_s2[0])
    periods = {float(m) for m in re.findall(r"servoj\(\[[^]]*\], 0, 0, ([\d.e+-]+),", text)}
    assert periods == {0.002}

"""Bad inputs to ``mimic plan``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _plan_argv,
    _plan_with,
    _set,
    _time_jump,
    _toml,
    _user_folder,
    _write,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("plan-time-jump", "plan",
      lambda w, d: ["plan", _plan_with(w, d, _time_jump), "--method", "exact",
                    "--out", str(d / "t.json")],
      says=("plan.csv", "time"), mem=True),
    C("plan-time-jump-retime", "plan",
      lambda w, d: ["plan", _plan_with(w, d, _time_jump), "--out", str(d / "t.json")],
      says=("plan.csv", "time"), mem=True),
    C("plan-text-cell", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: _set(df, 3, "x", "oops")),
                    "--out", str(d / "t.json")],
      says=("plan.csv", "x")),
    C("plan-nan-cell", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: _set(df, 3, "qw", np.nan)),
                    "--out", str(d / "t.json")],
      says=("plan.csv", "NaN")),
    C("plan-missing-column", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: df.drop(columns=["release"])),
                    "--out", str(d / "t.json")],
      says=("plan.csv", "release")),
    C("plan-one-row", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: df.iloc[:1]), "--out",
                    str(d / "t.json")],
      says=("plan.csv", "two waypoints")),
    C("plan-times-not-increasing", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: _set(df, 5, "time", 0.0)),
                    "--out", str(d / "t.json")],
      says=("plan.csv", "time")),
    C("plan-binary", "plan",
      lambda w, d: ["plan", str(_write(d / "plan.csv", bytes(range(256)) * 4)), "--out",
                    str(d / "t.json")],
      says=("plan.csv",)),
    C("plan-velocity-nan", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[limits]\nvelocity_deg_s = [nan, 180, 180, 180, 180, 180]\n")],
      says=("cfg.toml", "velocity_deg_s")),
    C("plan-velocity-text", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, '[limits]\nvelocity_deg_s = ["180", 180, 180, 180, 180, 180]\n')],
      says=("cfg.toml", "velocity_deg_s")),
    C("plan-check-rate-huge", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[limits]\ncheck_rate_hz = 1e9\n")],
      says=("cfg.toml", "check_rate_hz"), mem=True),
    C("plan-check-rate-tiny", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[limits]\ncheck_rate_hz = 1e-3\n")],
      says=("cfg.toml", "check_rate_hz")),
    C("plan-controller-rate-huge", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[controller]\nrate_hz = 1e9\n")],
      says=("cfg.toml", "rate_hz"), mem=True),
    C("plan-release-tolerance-huge", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[release]\ntolerance_rad = 1e9\n")],
      says=("cfg.toml", "tolerance")),
    C("plan-config-directory", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config", str(d)],
      says=("config",)),
    C("plan-bad-method", "plan",
      lambda w, d: ["plan", str(w.plan), "--method", "yolo", "--out", str(d / "t.json")],
      says=("yolo",)),
    C("plan-out-is-a-folder", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", _user_folder(d)], says=("mine", "folder")),
    C("plan-urscript-is-a-folder", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--urscript",
                    _user_folder(d)],
      says=("mine", "folder")),
    # the arm's own limits bound every exported program (issue 21, item 3): nothing written
    C("plan-limits-raised-past-the-arm", "plan",
      lambda w, d: _plan_argv(w, d, "[limits]\nvelocity_deg_s = [291, 291, 291, 291, 291, 291]\n"),
      says=("cfg.toml", "limits.velocity_deg_s[0]", "291 deg/s", "UR5e's datasheet 180 deg/s")),
    C("plan-joint-range-raised-for-a-1116-deg-base-move", "plan",
      lambda w, d: _plan_argv(w, d, "[limits]\nposition_lower_deg = [-1200, -360, -180, -360, "
                              "-360, -360]\nposition_upper_deg = [1200, 360, 180, 360, 360, 360]\n"
                              "[placement]\nstart_joints_deg = [1116, -60, 108, 120, 90, 0]\n"),
      says=("cfg.toml", "limits.position_upper_deg[0]", "1200 deg", "datasheet 360 deg")),
    C("plan-start-1116-deg-outside-the-range", "plan",
      lambda w, d: _plan_argv(w, d, "[placement]\nstart_joints_deg = [1116, -60, 108, 120, 90, 0]"
                              "\n"),
      says=("cfg.toml", "placement.start_joints_deg[0]", "1116 deg", "[-360, 360]")),
    C("plan-movej-a1000-v1000", "plan",
      lambda w, d: _plan_argv(w, d, "[controller]\napproach_speed_rad_s = 1000\n"
                              "approach_acceleration_rad_s2 = 1000\n"),
      says=("cfg.toml", "approach_speed_rad_s = 1000", "approach_acceleration_rad_s2 = 1000")),
    C("plan-acceleration-raised-past-the-ceiling", "plan",
      lambda w, d: _plan_argv(w, d, "[limits]\nacceleration_deg_s2 = [1e5, 300, 300, 300, 300, 300]"
                              "\n"),
      says=("cfg.toml", "limits.acceleration_deg_s2[0]", "100000 deg/s^2", "ceiling 2291.83")),
    C("plan-tool-speed-raised", "plan",
      lambda w, d: _plan_argv(w, d, "[limits]\ntool_speed = 9\n"),
      says=("cfg.toml", "limits.tool_speed = 9 m/s", "5 m/s")),
    C("plan-ur10e-at-ur5e-speeds", "plan",
      lambda w, d: _plan_argv(w, d, '[robot]\narm = "ur10e"\n[limits]\n'
                              "velocity_deg_s = [180, 180, 180, 180, 180, 180]\n"),
      says=("cfg.toml", "velocity_deg_s[0]", "UR10e's datasheet 120 deg/s")),
    C("plan-servoj-period-below-a-control-cycle", "plan",
      lambda w, d: _plan_argv(w, d, "[controller]\nrate_hz = 2000\n"),
      says=("cfg.toml", "controller.rate_hz = 2000", "500 Hz")),
    C("plan-missing-file", "plan",
      lambda w, d: ["plan", str(d / "none.csv"), "--out", str(d / "t.json")],
      says=("none.csv",)),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

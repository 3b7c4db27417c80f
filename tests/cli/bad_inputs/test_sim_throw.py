"""Bad inputs to ``mimic sim-throw``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _traj_fast,
    _traj_fast_with_limits,
    _traj_limits,
    _traj_no_release,
    _traj_points,
    _traj_release_far,
    _traj_saturating,
    _traj_time_jump,
    _traj_with,
    _user_folder,
    _write,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("sim-throw-time-jump", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_time_jump)],
      says=("traj.json",), mem=True),
    C("sim-throw-3x-speed", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_fast(3.3)), "--out", str(d / "r.json")],
      says=("traj.json", "velocity")),
    C("sim-throw-beyond-the-robot", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_fast_with_limits), "--out",
                    str(d / "r.json")],
      says=("traj.json", "UR5e")),
    C("sim-throw-stored-limits-raised", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_limits(velocity_deg_s=[291.0] * 6)),
                    "--out", str(d / "r.json")],
      says=("traj.json", "robot_config.limits.velocity_deg_s[0]", "291 deg/s", "datasheet 180")),
    C("sim-throw-3e6-points", "sim-throw",
      lambda w, d: ["sim-throw", _traj_points(w, d, 3_000_000), "--out", str(d / "r.json")],
      says=("traj.json", "MiB", "64 MiB", "50000 points"), mem=True),
    C("sim-throw-60000-points", "sim-throw",
      lambda w, d: ["sim-throw", _traj_points(w, d, 60_000), "--out", str(d / "r.json")],
      says=("traj.json", "60000 points", "bound of 50000 points"), mem=True),
    C("sim-throw-nan-limit", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_limits(
          velocity_deg_s=[float("nan")] * 6)), "--out", str(d / "r.json")],
      says=("traj.json", "limits")),
    C("sim-throw-torque-saturating-jerk", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_saturating), "--out", str(d / "r.json")],
      says=("traj.json", "robot_config.limits.acceleration_deg_s2[0]", "ceiling 2291.83")),
    C("sim-throw-trigger-never-fires", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_release_far), "--out",
                    str(d / "r.json")],
      says=("trigger", "r.json"), new=("r.json",)),
    C("sim-throw-no-release", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_no_release), "--out",
                    str(d / "r.json")],
      says=("traj.json", "release")),
    C("sim-throw-version", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, lambda t: t.update(version=42))],
      says=("traj.json", "version")),
    C("sim-throw-not-json", "sim-throw",
      lambda w, d: ["sim-throw", str(_write(d / "traj.json", b"\x89PNG\x00\xff" * 20))],
      says=("traj.json",)),
    C("sim-throw-missing", "sim-throw",
      lambda w, d: ["sim-throw", str(d / "none.json")], says=("none.json",)),
    C("sim-throw-out-is-a-folder", "sim-throw",
      lambda w, d: ["sim-throw", str(w.traj), "--out", _user_folder(d)], says=("mine", "folder")),
    C("sim-throw-negative-delay", "sim-throw",
      lambda w, d: ["sim-throw", str(w.traj), "--gripper-delay", "-1"],
      says=("--gripper-delay",)),
    C("sim-throw-target-nan", "sim-throw",
      lambda w, d: ["sim-throw", str(w.traj), "--target", "nan", "0", "0"], says=("target",)),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

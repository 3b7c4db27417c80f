"""`mimic plan --ros2-bag/--ros2-goal`: the trajectory as a ROS 2 bag of JointTrajectory and as a
FollowJointTrajectory goal, both read back (rosbags, a YAML loader) and checked against
TRAJ.json value by value."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mimic.cli import app


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from mimic.plan import write_plan_csv
    from mimic.robot.reference import reference_throw

    d = tmp_path_factory.mktemp("ros2")
    write_plan_csv(reference_throw(), d / "plan.csv")
    argv = ["plan", str(d / "plan.csv"), "--method", "retime", "--out", str(d / "traj.json")]
    argv += ["--ros2-bag", str(d / "throw_bag"), "--ros2-goal", str(d / "goal.yaml")]
    res = CliRunner().invoke(app, argv)
    assert res.exit_code == 0, res.output
    return d, json.loads((d / "traj.json").read_text())


def _seconds(t) -> float:
    sec, nsec = (t["sec"], t["nanosec"]) if isinstance(t, dict) else (t.sec, t.nanosec)
    return sec + nsec * 1e-9


def test_bag_holds_the_trajectory(exported):
    from mimic.robot.ros2 import TOPIC, read_trajectory_bag

    d, traj = exported
    assert (d / "throw_bag" / "metadata.yaml").is_file()
    (msg,) = read_trajectory_bag(d / "throw_bag")
    assert list(msg.joint_names) == traj["joint_names"]
    assert traj["joint_names"][0] == "shoulder_pan_joint"
    assert len(msg.points) == len(traj["points"])
    for got, want in zip(msg.points, traj["points"], strict=True):
        np.testing.assert_array_equal(got.positions, want["positions"])
        np.testing.assert_array_equal(got.velocities, want["velocities"])
        np.testing.assert_array_equal(got.accelerations, want["accelerations"])
        assert _seconds(got.time_from_start) == _seconds(want["time_from_start"])
    assert TOPIC.endswith("scaled_joint_trajectory_controller/joint_trajectory")


def test_goal_yaml_holds_the_trajectory_and_the_release(exported):
    from ruamel.yaml import YAML

    d, traj = exported
    text = (d / "goal.yaml").read_text()
    goal = YAML(typ="safe", pure=True).load(text)
    points = goal["trajectory"]["points"]
    assert goal["trajectory"]["joint_names"] == traj["joint_names"]
    assert len(points) == len(traj["points"])
    for got, want in zip(points, traj["points"], strict=True):
        assert got["positions"] == want["positions"]
        assert got["velocities"] == want["velocities"]
        assert got["time_from_start"] == want["time_from_start"]
    assert f"t = {traj['release']['time']:.3f} s" in text
    assert "set_io" in text and "follow_joint_trajectory" in text


def test_existing_bag_is_refused_before_planning(exported):
    d, _ = exported
    argv = ["plan", str(d / "plan.csv"), "--out", str(d / "t2.json"), "--ros2-bag", str(d)]
    res = CliRunner().invoke(app, argv)
    assert res.exit_code == 1
    assert "exists" in res.output and not (d / "t2.json").exists()

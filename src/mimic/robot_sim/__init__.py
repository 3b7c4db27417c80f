"""MuJoCo throw simulation: a UR5e-like arm tracks a TRAJ.json, the release trigger opens the
gripper, and the bottle's flight (gravity + quadratic air drag) gives the landing point and miss.

``MUJOCO_GL`` is set to ``egl`` (headless offscreen rendering) unless already chosen; it must be
set before mujoco is first imported, hence here.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from mimic.robot.traj_json import TrajFile  # noqa: E402  (the one TRAJ.json type)
from mimic.robot_sim.config import ControlSpec, GripperSpec, SceneConfig  # noqa: E402
from mimic.robot_sim.execute import (  # noqa: E402
    ThrowResult,
    simulate_release,
    simulate_throw,
)
from mimic.robot_sim.scene import Scene, SceneSpec, build_mjcf, build_scene  # noqa: E402
from mimic.robot_sim.trajectory import (  # noqa: E402
    SimulationError,
    load_trajectory,
    trajectory_dict,
)

__all__ = [
    "ControlSpec",
    "GripperSpec",
    "Scene",
    "SceneConfig",
    "SceneSpec",
    "SimulationError",
    "ThrowResult",
    "TrajFile",
    "build_mjcf",
    "build_scene",
    "load_trajectory",
    "simulate_release",
    "simulate_throw",
    "trajectory_dict",
]

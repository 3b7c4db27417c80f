"""MuJoCo throw simulation: a UR5e-like arm tracks a TRAJ.json, the release trigger opens the
gripper, and the bottle's flight (gravity + quadratic air drag) gives the landing point and miss.

``MUJOCO_GL`` is set to ``egl`` (headless offscreen rendering) unless already chosen; it must be
set before mujoco is first imported, hence here. The names below load their module on first use
(PEP 562), so that importing the settings (:mod:`mimic.robot_sim.config`, which ``mimic
sim-throw --help`` does to build its options) does not load MuJoCo and the planner.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from mimic.lazy import lazy_getattr

os.environ.setdefault("MUJOCO_GL", "egl")

#: public name -> the module that defines it
_EXPORTS = {
    "TrajFile": "mimic.robot.traj_json",
    "ControlSpec": "mimic.robot_sim.config",
    "GripperSpec": "mimic.robot_sim.config",
    "SceneConfig": "mimic.robot_sim.config",
    "ThrowResult": "mimic.robot_sim.execute",
    "simulate_release": "mimic.robot_sim.execute",
    "simulate_throw": "mimic.robot_sim.execute",
    "Scene": "mimic.robot_sim.scene",
    "SceneSpec": "mimic.robot_sim.scene",
    "build_mjcf": "mimic.robot_sim.scene",
    "build_scene": "mimic.robot_sim.scene",
    "SimulationError": "mimic.robot_sim.trajectory",
    "load_trajectory": "mimic.robot_sim.trajectory",
    "trajectory_dict": "mimic.robot_sim.trajectory",
}

if TYPE_CHECKING:
    from mimic.robot.traj_json import TrajFile
    from mimic.robot_sim.config import ControlSpec, GripperSpec, SceneConfig
    from mimic.robot_sim.execute import ThrowResult, simulate_release, simulate_throw
    from mimic.robot_sim.scene import Scene, SceneSpec, build_mjcf, build_scene
    from mimic.robot_sim.trajectory import SimulationError, load_trajectory, trajectory_dict


__getattr__ = lazy_getattr(__name__, _EXPORTS)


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

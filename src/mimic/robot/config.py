"""Robot configuration (UR5e execution of a plan), loaded from TOML.

Every key is optional with a documented default (see the README section "Robot"); unknown keys are
an error. Angles a user types are in degrees (``*_deg``); everything else is SI.

Frames: the robot base frame of the UR (z up, the arm's throwing direction is ``+x``); the mocap
world frame of the demonstrations (z up, throws along ``-x``); the tool (TCP) frame, offset from the
flange by ``tool``.
"""

from __future__ import annotations

import os
from typing import Literal

import numpy as np
from pydantic import Field, model_validator
from scipy.spatial.transform import Rotation

from mimic.config import StrictModel, load_toml_model
from mimic.robot import ur5e

Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]

#: Joint configuration (deg) of the default start: TCP at (-0.068, -0.214, 0.278) m in the base
#: frame, gripper pointing forward (+x, the robot's throwing direction), |sin q5| = 1, |sin q3| =
#: 0.95. Chosen by a search over start configurations (random, then local refinement) as the one
#: that plans all 20 demonstrations of a simulated compact session (``mimic simulate``, seed 0)
#: with the smallest slow-down: a human swing spans ~1 m forward and ~0.6 m up, which must stay
#: within reach and on one side of the base axis (crossing it is the shoulder singularity).
DEFAULT_START_JOINTS_DEG: Vec6 = (36.0, -60.0, 108.0, 120.0, 90.0, 0.0)


class ToolConfig(StrictModel):
    """The tool centre point (TCP, where the bottle sits in the gripper) relative to the flange."""

    #: Offset of the TCP in the flange frame (m): a gripper with the bottle ~18 cm out.
    offset: Vec3 = (0.0, 0.0, 0.18)
    #: Rotation of the TCP frame relative to the flange (roll, pitch, yaw about x, y, z, deg).
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        """Flange -> TCP homogeneous transform [4, 4]."""
        t = np.eye(4)
        t[:3, :3] = Rotation.from_euler("xyz", self.rpy_deg, degrees=True).as_matrix()
        t[:3, 3] = self.offset
        return t


class PlacementConfig(StrictModel):
    """Where a plan (relative to its motion start, mocap axes) goes in the robot base frame.

    The paper anchors a plan at the robot's current tool pose: waypoint 0 is the start pose, later
    positions are the plan's displacements rotated by ``mocap_to_robot_rpy_deg``; orientations
    apply the plan's rotation relative to its first waypoint to the start orientation.
    """

    #: Joint configuration (deg) the robot starts from; the start tool pose is its FK (with the
    #: tool offset) unless ``start_position`` / ``start_rpy_deg`` are given. It also picks the IK
    #: branch (shoulder, elbow, wrist) the whole path stays on.
    start_joints_deg: Vec6 = DEFAULT_START_JOINTS_DEG
    #: Start TCP position in the base frame (m); None: FK of ``start_joints_deg``.
    start_position: Vec3 | None = None
    #: Start TCP orientation (roll, pitch, yaw, deg, extrinsic xyz) in the base frame; None: FK.
    start_rpy_deg: Vec3 | None = None
    #: Rotation taking mocap-world vectors to the robot base frame (roll, pitch, yaw, deg). The
    #: default (yaw 180) maps the demonstrations' throw axis -x onto the robot's +x.
    mocap_to_robot_rpy_deg: Vec3 = (0.0, 0.0, 180.0)
    #: Savitzky-Golay smoothing of the plan's positions and orientations before IK (window in s,
    #: 0 = off). Plans taken from mocap data carry its noise (0.2 mm, 0.002 rad per frame), which
    #: differentiated twice at 100 Hz is tens of rad/s^2 of joint acceleration; a cubic fit over
    #: 0.15 s removes it and leaves a smooth (e.g. minimum-jerk) path practically unchanged.
    smooth_window_s: float = Field(0.15, ge=0)
    smooth_polyorder: int = Field(3, ge=1, le=5)

    def rotation(self) -> Rotation:
        """Mocap-world -> robot-base rotation."""
        return Rotation.from_euler("xyz", self.mocap_to_robot_rpy_deg, degrees=True)


class LimitsConfig(StrictModel):
    """Joint limits. Defaults: UR5e data sheet (+-360 deg; elbow +-180 deg; 180 deg/s)."""

    position_lower_deg: Vec6 = (-360.0, -360.0, -180.0, -360.0, -360.0, -360.0)
    position_upper_deg: Vec6 = (360.0, 360.0, 180.0, 360.0, 360.0, 360.0)
    velocity_deg_s: Vec6 = (180.0, 180.0, 180.0, 180.0, 180.0, 180.0)
    #: UR does not publish joint acceleration limits; these are conservative for a 5 kg arm
    #: throwing a light bottle (the controller's own limit is higher).
    acceleration_deg_s2: Vec6 = (800.0, 800.0, 800.0, 1000.0, 1000.0, 1000.0)
    #: TOPP-RA enforces velocity and acceleration limits only at its grid points: it plans with
    #: the limits scaled by this factor, and the result is checked densely against the full limits.
    margin: float = Field(0.95, gt=0, le=1)
    #: Dense check rate of the final trajectory (Hz).
    check_rate_hz: float = Field(1000.0, gt=0)

    @model_validator(mode="after")
    def _ordered(self) -> LimitsConfig:
        if any(
            lo >= hi
            for lo, hi in zip(self.position_lower_deg, self.position_upper_deg, strict=True)
        ):
            raise ValueError("every position_lower_deg must be below position_upper_deg")
        if min(self.velocity_deg_s) <= 0 or min(self.acceleration_deg_s2) <= 0:
            raise ValueError("velocity and acceleration limits must be positive")
        return self

    @property
    def lower(self) -> np.ndarray:
        return np.deg2rad(self.position_lower_deg)

    @property
    def upper(self) -> np.ndarray:
        return np.deg2rad(self.position_upper_deg)

    @property
    def velocity(self) -> np.ndarray:
        return np.deg2rad(self.velocity_deg_s)

    @property
    def acceleration(self) -> np.ndarray:
        return np.deg2rad(self.acceleration_deg_s2)


class WorkspaceConfig(StrictModel):
    """Where the TCP may go (base frame, m) and how close to a singularity the arm may come."""

    min_xyz: Vec3 = (-1.1, -1.1, 0.05)
    max_xyz: Vec3 = (1.1, 1.1, 1.3)
    #: Largest distance of the wrist centre from the shoulder (m); the arm's geometric reach is
    #: |a2| + |a3| = 0.817 m, kept off the stretched (elbow-singular) limit.
    max_reach: float = Field(0.81, gt=0)
    #: Singularities (factors of det J, see mimic.robot.ur5e): refuse a waypoint where
    #: |sin q5| (wrist), |sin q3| (elbow) or the shoulder distance (m) falls below these.
    wrist_min: float = Field(0.05, ge=0)
    elbow_min: float = Field(0.05, ge=0)
    shoulder_min: float = Field(0.05, ge=0)
    #: Largest joint change between consecutive waypoints (rad): more is a branch flip, refused.
    max_joint_step: float = Field(0.35, gt=0)

    @model_validator(mode="after")
    def _box(self) -> WorkspaceConfig:
        if any(lo >= hi for lo, hi in zip(self.min_xyz, self.max_xyz, strict=True)):
            raise ValueError("every min_xyz must be below max_xyz")
        return self


class ReleaseConfig(StrictModel):
    """Release trigger (paper Section 5.4)."""

    #: The release waypoint is the first whose release output reaches this.
    threshold: float = Field(0.5, gt=0, le=1)
    #: The gripper opens when every joint is within this of the release joint state (rad).
    tolerance: float = Field(0.05, gt=0)


class TimingConfig(StrictModel):
    """Time parametrization."""

    method: Literal["retime", "exact"] = "retime"
    #: ``retime``: stretch the time-optimal trajectory to the demonstrated duration when that is
    #: slower (the paper's choice); False keeps the time-optimal one.
    match_duration: bool = True
    #: ``exact``: when the demonstrated timing breaks a limit, slow it down uniformly by the
    #: smallest factor that fits instead of refusing.
    scale_to_fit: bool = False


class ControllerConfig(StrictModel):
    """URScript export."""

    #: Control rate of the arm (Hz): 500 on e-Series. servoj streams one sample per period.
    rate_hz: float = Field(500.0, gt=0)
    servoj_lookahead_s: float = Field(0.1, ge=0.03, le=0.2)
    servoj_gain: float = Field(300.0, ge=100, le=2000)
    #: movej to the start configuration before the throw (rad/s, rad/s^2).
    approach_speed: float = Field(0.5, gt=0)
    approach_acceleration: float = Field(0.8, gt=0)
    #: Tool digital output that opens the gripper, and the level that means "open".
    gripper_output: int = Field(0, ge=0, le=1)
    gripper_open_level: bool = True
    #: Deceleration of the final stopj (rad/s^2).
    stop_acceleration: float = Field(4.0, gt=0)


class RobotConfig(StrictModel):
    """Everything `mimic plan` needs to turn a Cartesian plan into a UR5e joint trajectory."""

    tool: ToolConfig = ToolConfig()
    placement: PlacementConfig = PlacementConfig()
    limits: LimitsConfig = LimitsConfig()
    workspace: WorkspaceConfig = WorkspaceConfig()
    release: ReleaseConfig = ReleaseConfig()
    timing: TimingConfig = TimingConfig()
    controller: ControllerConfig = ControllerConfig()

    def start_joints(self) -> np.ndarray:
        """The start joint configuration (rad)."""
        return np.deg2rad(self.placement.start_joints_deg)

    def start_pose(self) -> np.ndarray:
        """Start TCP pose [4, 4] in the base frame (explicit keys, else FK of the start joints)."""
        t = ur5e.fk(self.start_joints(), tool=self.tool.matrix())
        p = self.placement
        if p.start_position is not None:
            t[:3, 3] = p.start_position
        if p.start_rpy_deg is not None:
            t[:3, :3] = Rotation.from_euler("xyz", p.start_rpy_deg, degrees=True).as_matrix()
        return t


def load_robot_config(path: str | os.PathLike[str] | None) -> RobotConfig:
    """Read a robot TOML config (None: defaults); errors name the file and key."""
    return load_toml_model(path, RobotConfig)

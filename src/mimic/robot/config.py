"""Robot configuration (UR5e execution of a plan), loaded from TOML.

Every key is optional with a documented default (see the README section "Robot"); unknown keys are
an error. Angles a user types are in degrees (``*_deg``); everything else is SI.

Frames: the robot base frame of the UR (z up, the arm's throwing direction is ``+x``); the mocap
world frame of the demonstrations (z up, throws along ``-x``); the tool (TCP) frame, offset from the
flange by ``tool``.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from mimic.config import StrictModel, load_toml_model
from mimic.features import RELEASE_THRESHOLD
from mimic.physics import GRAVITY
from mimic.robot.arms import ARMS, Arm
from mimic.robot.limits import check_config_within_arm

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]

#: Joint configuration (deg) of the default start: TCP at (-0.068, -0.214, 0.278) m in the base
#: frame, gripper pointing forward (+x, the robot's throwing direction), |sin q5| = 1, |sin q3| =
#: 0.95. Chosen by a search over start configurations (random, then local refinement) as the one
#: that plans all 20 demonstrations of a simulated compact session (``mimic simulate``, seed 0)
#: with the smallest slow-down: a human swing spans ~1 m forward and ~0.6 m up, which must stay
#: within reach and on one side of the base axis (crossing it is the shoulder singularity).
DEFAULT_START_JOINTS_DEG: Vec6 = (36.0, -60.0, 108.0, 120.0, 90.0, 0.0)


#: Default trigger tolerance (rad, every joint): the gripper opens when every joint is within it
#: of the release joint state (``[release] tolerance``).
TRIGGER_TOLERANCE_RAD = 0.05


class ToolConfig(StrictModel):
    """The tool centre point (TCP, where the bottle sits in the gripper) relative to the flange."""

    #: Offset of the TCP in the flange frame (m): a gripper with the bottle ~18 cm out.
    offset: Vec3 = Field(
        (0.0, 0.0, 0.18),
        description="TCP offset in the flange frame (m): a gripper with the bottle ~18 cm out.",
    )
    #: Rotation of the TCP frame relative to the flange (roll, pitch, yaw about x, y, z, deg).
    rpy_deg: Vec3 = Field(
        (0.0, 0.0, 0.0),
        description="TCP frame rotation from the flange (roll, pitch, yaw about x, y, z; deg).",
    )

    def matrix(self) -> np.ndarray:
        """Flange -> TCP homogeneous transform [4, 4]."""
        t = np.eye(4)
        from scipy.spatial.transform import Rotation  # here: the settings load no SciPy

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
    start_joints_deg: Vec6 = Field(
        DEFAULT_START_JOINTS_DEG,
        description="Joint configuration the robot starts from (deg); also picks the IK branch.",
    )
    #: Start TCP position in the base frame (m); None: FK of ``start_joints_deg``.
    start_position: Vec3 | None = Field(
        None, description="Start TCP position in the base frame (m); None: FK of start_joints_deg."
    )
    #: Start TCP orientation (roll, pitch, yaw, deg, extrinsic xyz) in the base frame; None: FK.
    start_rpy_deg: Vec3 | None = Field(
        None, description="Start TCP orientation (roll, pitch, yaw, extrinsic xyz; deg); None: FK."
    )
    #: Rotation taking mocap-world vectors to the robot base frame (roll, pitch, yaw, deg). The
    #: default (yaw 180) maps the demonstrations' throw axis -x onto the robot's +x.
    mocap_to_robot_rpy_deg: Vec3 = Field(
        (0.0, 0.0, 180.0),
        description="Mocap to base rotation (roll, pitch, yaw; deg): yaw 180 maps -x onto +x.",
    )
    #: Where the robot base stands relative to its default place (m, mocap axes): by default
    #: the plan's motion start (the mocap datum the targets are relative to) coincides with the
    #: start TCP; moving the base by this much moves every target by its opposite in the base
    #: frame. The robot's own start pose stays. ``mimic place`` proposes it.
    base_offset_m: Vec3 = Field(
        (0.0, 0.0, 0.0),
        description="Robot base displacement from its default place (m, mocap axes); moves the "
        "targets in the base frame (mimic place proposes it).",
    )
    #: Savitzky-Golay smoothing of the plan's positions and orientations before IK (window in s,
    #: 0 = off). Plans taken from mocap data carry its noise (0.2 mm, 0.002 rad per frame), which
    #: differentiated twice at 100 Hz is tens of rad/s^2 of joint acceleration; a cubic fit over
    #: 0.15 s removes it and leaves a smooth (e.g. minimum-jerk) path practically unchanged.
    smooth_window_s: float = Field(
        0.15,
        ge=0,
        description="Savitzky-Golay smoothing window of the plan before IK (s; 0 = off).",
    )
    smooth_polyorder: int = Field(3, ge=1, le=5, description="Polynomial order of that smoothing.")

    def rotation(self) -> Rotation:
        """Mocap-world -> robot-base rotation."""
        from scipy.spatial.transform import Rotation  # here: the settings load no SciPy

        return Rotation.from_euler("xyz", self.mocap_to_robot_rpy_deg, degrees=True)


class LimitsConfig(StrictModel):
    """Joint and tool limits. Defaults: UR5e data sheet (+-360 deg; elbow +-180 deg; 180 deg/s).

    Acceleration is an assumption: UR publishes no joint acceleration limits, and Universal
    Robots' forum advises staying at or below 300 deg/s^2 for a loaded arm in regular use (the
    controller accepts more, at the cost of torque and wear); 300 deg/s^2 = 5.24 rad/s^2 on every
    joint is the default. The throw's run-up with 180 deg/s joints needs no more.
    """

    position_lower_deg: Vec6 = Field(
        (-360.0, -360.0, -180.0, -360.0, -360.0, -360.0),
        description="Lower joint position limits (deg).",
    )
    position_upper_deg: Vec6 = Field(
        (360.0, 360.0, 180.0, 360.0, 360.0, 360.0), description="Upper joint position limits (deg)."
    )
    velocity_deg_s: Vec6 = Field(
        (180.0, 180.0, 180.0, 180.0, 180.0, 180.0), description="Joint speed limits (deg/s)."
    )
    #: Assumed joint acceleration limits (see the class docstring: UR forum, <= 300 deg/s^2).
    acceleration_deg_s2: Vec6 = Field(
        (300.0, 300.0, 300.0, 300.0, 300.0, 300.0),
        description="Assumed joint acceleration limits (deg/s^2; UR publishes none).",
    )
    #: TCP speed limit (m/s), checked densely: UR's safety system limits the tool speed and
    #: 5 m/s is the most it can be set to.
    tool_speed: float = Field(
        5.0, gt=0, description="TCP speed limit, checked densely (m/s; 5 is the most UR allows)."
    )
    #: TOPP-RA enforces velocity and acceleration limits only at its grid points: it plans with
    #: the limits scaled by this factor, and the result is checked densely against the full limits.
    margin: float = Field(
        0.95,
        gt=0,
        le=1,
        description="TOPP-RA plans with the limits scaled by this factor (ratio, 0-1).",
    )
    #: Dense check rate of the final trajectory (Hz), 100-100000: slower would skip the dense
    #: check between grid points; faster only costs memory (1e9 Hz would be ~10^10 samples).
    check_rate_hz: float = Field(
        1000.0,
        ge=100.0,
        le=100_000.0,
        description="Rate of the dense limit check of the final trajectory (Hz).",
    )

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

    renamed_keys: ClassVar[dict[str, str]] = {
        "max_reach": "max_reach_m",
        "shoulder_min": "shoulder_min_m",
        "max_joint_step": "max_joint_step_rad",
    }

    min_xyz: Vec3 = Field(
        (-1.1, -1.1, 0.05),
        description="Lower corner of the TCP's allowed box in the base frame (m).",
    )
    max_xyz: Vec3 = Field(
        (1.1, 1.1, 1.3), description="Upper corner of the TCP's allowed box in the base frame (m)."
    )
    #: Largest distance of the wrist centre from the shoulder (m); the arm's geometric reach is
    #: |a2| + |a3| = 0.817 m, kept off the stretched (elbow-singular) limit.
    max_reach_m: float = Field(
        0.81,
        gt=0,
        description="Largest wrist-centre distance from the shoulder (m; geometric reach 0.817).",
    )
    #: Singularities (factors of det J, see mimic.robot.ur5e): refuse a waypoint where
    #: |sin q5| (wrist), |sin q3| (elbow) or the shoulder distance (m) falls below these.
    wrist_min: float = Field(
        0.05,
        ge=0,
        description="Refuse a waypoint where |sin q5| (wrist singularity) falls below this.",
    )
    elbow_min: float = Field(
        0.05,
        ge=0,
        description="Refuse a waypoint where |sin q3| (elbow singularity) falls below this.",
    )
    shoulder_min_m: float = Field(
        0.05,
        ge=0,
        description="Refuse a waypoint closer than this to the shoulder singularity (m).",
    )
    #: Largest joint change between consecutive waypoints (rad): more is a branch flip, refused.
    max_joint_step_rad: float = Field(
        0.35,
        gt=0,
        description="Largest joint change between waypoints (rad); more is a branch flip.",
    )

    @model_validator(mode="after")
    def _box(self) -> WorkspaceConfig:
        if any(lo >= hi for lo, hi in zip(self.min_xyz, self.max_xyz, strict=True)):
            raise ValueError("every min_xyz must be below max_xyz")
        return self


class CollisionConfig(StrictModel):
    """Table and self-collision clearances (capsule model, see :mod:`mimic.robot.collision`).

    Checked densely on ``throw`` trajectories; ``retime`` / ``exact`` stay as they were (the
    paper's methods) and are not checked: on the reference throw their forward swing folds the
    forearm onto the held bottle in this model."""

    renamed_keys: ClassVar[dict[str, str]] = {
        "table_clearance": "table_clearance_m",
        "self_clearance": "self_clearance_m",
    }

    #: Height of the table top the robot is mounted on, in the base frame (m).
    table_z: float = Field(0.0, description="Height of the table top in the base frame (m).")
    #: Smallest distance of any moving link, the gripper or the bottle from the table top (m).
    table_clearance_m: float = Field(
        0.02,
        ge=0,
        description="Smallest distance of links, gripper or bottle from the table top (m).",
    )
    #: Smallest distance between the surfaces of non-adjacent link capsules (m).
    self_clearance_m: float = Field(
        0.005, ge=0, description="Smallest distance between non-adjacent link capsules (m)."
    )


class ReleaseConfig(StrictModel):
    """Release trigger (paper Section 5.4; the trigger itself is mimic.robot.trigger)."""

    renamed_keys: ClassVar[dict[str, str]] = {"tolerance": "tolerance_rad"}

    #: The release waypoint is the first whose release output exceeds this (``g > threshold``,
    #: :func:`mimic.features.release_index`).
    threshold: float = Field(
        RELEASE_THRESHOLD,
        ge=0,
        lt=1,
        description="The release waypoint is the first whose release output exceeds this (0-1).",
    )
    #: The gripper opens when every joint is within this of the release joint state (rad), at
    #: most 0.5 rad (a wider trigger fires far from the release, e.g. at t = 0).
    tolerance_rad: float = Field(
        TRIGGER_TOLERANCE_RAD,
        gt=0,
        le=0.5,
        description="Trigger: open when every joint is within this of the release state (rad).",
    )


class TimingConfig(StrictModel):
    """Time parametrization."""

    method: Literal["retime", "exact", "throw"] = Field(
        "retime",
        description="Timing: retime (TOPP-RA, stretched to the demonstration), exact or throw.",
    )
    #: ``retime``: stretch the time-optimal trajectory to the demonstrated duration when that is
    #: slower (the paper's choice); False keeps the time-optimal one.
    match_duration: bool = Field(
        True,
        description="retime: stretch the time-optimal trajectory to the demonstrated duration.",
    )
    #: ``exact``: when the demonstrated timing breaks a limit, slow it down uniformly by the
    #: smallest factor that fits instead of refusing.
    scale_to_fit: bool = Field(
        False, description="exact: slow a limit-breaking timing down uniformly instead of refusing."
    )


class ThrowConfig(StrictModel):
    """Throw-aware execution (``--method throw``, :mod:`mimic.robot.throw`).

    The policy's start pose, backswing and release region/time are kept; the release velocity is
    set by the drag ballistics for the commanded target; the release joint state is searched
    near the plan's release waypoint; run-up and braking are jerk-limited (ruckig).
    """

    renamed_keys: ClassVar[dict[str, str]] = {
        "search_radius": "search_radius_m",
        "drag_coefficient": "drag_k",
    }

    #: Release positions are searched within this distance of the plan's release point (m).
    search_radius_m: float = Field(
        0.45,
        gt=0,
        description="Release positions are searched within this distance of the plan's (m).",
    )
    #: Largest rotation of the tool at release away from the plan's release orientation (deg).
    tilt_max_deg: float = Field(
        90.0,
        ge=0,
        le=180,
        description="Largest tool rotation at release from the plan's release orientation (deg).",
    )
    #: Joint-speed margin at release: every joint at most (1 - margin) of its speed limit, for
    #: the exact release velocity (the min-max LP), not only for the speed bound.
    speed_margin: float = Field(
        0.1,
        ge=0,
        lt=1,
        description="Every joint at release at most (1 - margin) of its speed limit (ratio).",
    )
    #: Launch elevations searched (deg above horizontal) and the grid step.
    elevation_deg: tuple[float, float] = Field(
        (10.0, 60.0), description="Launch elevations searched, low and high (deg above horizontal)."
    )
    elevation_step_deg: float = Field(
        5.0, ge=0.1, description="Grid step of the launch elevations (deg)."
    )
    #: Joint jerk limits of the run-up and braking (deg/s^3): an assumption (UR publishes none);
    #: 3000 deg/s^3 ramps to the 300 deg/s^2 acceleration limit in 0.1 s.
    jerk_deg_s3: Vec6 = Field(
        (3000.0, 3000.0, 3000.0, 3000.0, 3000.0, 3000.0),
        description="Assumed joint jerk limits of the run-up and braking (deg/s^3).",
    )
    #: Candidate release poses sampled in the search ball (plus the plan's own release pose).
    candidates: int = Field(
        600, ge=1, le=1_000_000, description="Candidate release poses sampled in the search ball."
    )
    #: Candidate release poses anywhere in the arm's reach, any tool orientation: the plan's
    #: release region is the first guess, not the constraint.
    wide_candidates: int = Field(
        1200,
        ge=0,
        le=1_000_000,
        description="Candidate release poses anywhere in reach, any tool orientation.",
    )
    #: Release states (fast enough for the target, cheapest first) whose wind-up and braking
    #: lines are screened for joint limits, table and self-collision.
    max_candidates: int = Field(
        1000,
        ge=1,
        le=1_000_000,
        description="Release states screened for a wind-up and braking within the limits.",
    )
    #: Run-up / braking directions per release state: the least-effort joint velocity plus
    #: this many others with the same tool velocity (its null space).
    braking_variants: int = Field(
        3, ge=0, le=64, description="Extra run-up/braking directions per release state."
    )
    #: Screened candidates built and checked densely before the plan is refused.
    max_attempts: int = Field(
        12,
        ge=1,
        le=100_000,
        description="Screened candidates built and checked densely before refusing.",
    )
    #: Drag coefficient k (1/m) of a = -g e_z - k |v| v; None: the dataset's (median of the
    #: training demonstrations' fitted k, as the metrics fly), else
    #: :data:`mimic.robot.release_physics.DEFAULT_DRAG_K` (0.17, an empty 0.5 l PET bottle).
    drag_k: float | None = Field(
        None,
        ge=0,
        description="Drag k (1/m) of a = -g e_z - k|v|v; None: the dataset's, else 0.17.",
    )
    gravity: float = Field(
        GRAVITY, gt=0, description="Gravitational acceleration of the ballistics (m/s^2)."
    )
    #: RK4 step of the ballistic search (s); the chosen release is re-solved at a tenth of it.
    flight_step_s: float = Field(
        0.004,
        ge=1e-4,
        le=0.05,
        description="RK4 step of the ballistic search (s); the chosen release at a tenth of it.",
    )
    #: Gripper opening delay (s) the trigger compensates: it fires this long before the release.
    gripper_delay_s: float = Field(
        0.03, ge=0, description="Gripper opening delay the trigger compensates by firing early (s)."
    )
    #: Seed of the candidate sampling (same seed, same plan).
    seed: int = Field(0, description="Seed of the candidate sampling (same seed, same plan).")

    @model_validator(mode="after")
    def _range(self) -> ThrowConfig:
        lo, hi = self.elevation_deg
        if not -80 <= lo <= hi <= 85:
            raise ValueError("elevation_deg must be [low, high] with -80 <= low <= high <= 85")
        if min(self.jerk_deg_s3) <= 0:
            raise ValueError("jerk limits must be positive")
        return self

    @property
    def jerk(self) -> np.ndarray:
        return np.deg2rad(self.jerk_deg_s3)


class ControllerConfig(StrictModel):
    """URScript export."""

    renamed_keys: ClassVar[dict[str, str]] = {
        "approach_speed": "approach_speed_rad_s",
        "approach_acceleration": "approach_acceleration_rad_s2",
        "stop_acceleration": "stop_acceleration_rad_s2",
    }

    #: Control rate of the arm (Hz): 500 on e-Series. servoj streams one sample per period.
    rate_hz: float = Field(
        500.0,
        ge=10.0,
        le=10_000.0,
        description="Control rate of the arm (Hz; 500 on e-Series): one servoj sample per period.",
    )
    servoj_lookahead_s: float = Field(
        0.1, ge=0.03, le=0.2, description="servoj lookahead time (s)."
    )
    servoj_gain: float = Field(300.0, ge=100, le=2000, description="servoj proportional gain.")
    #: movej to the start configuration before the throw (rad/s, rad/s^2).
    approach_speed_rad_s: float = Field(
        0.5, gt=0, description="Joint speed of the movej to the start configuration (rad/s)."
    )
    approach_acceleration_rad_s2: float = Field(
        0.8, gt=0, description="Joint acceleration of the movej to the start (rad/s^2)."
    )
    #: Tool digital output that opens the gripper, and the level that means "open".
    gripper_output: int = Field(
        0, ge=0, le=1, description="Tool digital output that opens the gripper (0 or 1)."
    )
    gripper_open_level: bool = Field(True, description="Output level that means open.")
    #: Deceleration of the final stopj (rad/s^2).
    stop_acceleration_rad_s2: float = Field(
        4.0, gt=0, description="Deceleration of the final stopj (rad/s^2)."
    )


class ArmConfig(StrictModel):
    """Which arm executes the throw (:mod:`mimic.robot.arms`). Its joint speed limits and reach
    are the defaults of ``limits.velocity_deg_s`` and ``workspace`` (keys set here win)."""

    arm: Literal["ur3e", "ur5e", "ur10e", "ur16e"] = Field(
        "ur5e", description="The arm: ur3e, ur5e, ur10e or ur16e (UR e-Series)."
    )


class RobotConfig(StrictModel):
    """Everything `mimic plan` needs to turn a Cartesian plan into a UR5e joint trajectory."""

    tool: ToolConfig = Field(
        ToolConfig(), description="The tool centre point relative to the flange."
    )
    placement: PlacementConfig = Field(
        PlacementConfig(), description="Where a plan goes in the robot base frame."
    )
    robot: ArmConfig = Field(ArmConfig(), description="The arm model (UR e-Series).")
    limits: LimitsConfig = Field(LimitsConfig(), description="Joint and tool limits.")
    workspace: WorkspaceConfig = Field(
        WorkspaceConfig(), description="Where the TCP may go, and singularity margins."
    )
    collision: CollisionConfig = Field(
        CollisionConfig(), description="Table and self-collision clearances."
    )
    release: ReleaseConfig = Field(ReleaseConfig(), description="Release trigger.")
    timing: TimingConfig = Field(TimingConfig(), description="Time parametrization.")
    throw: ThrowConfig = Field(ThrowConfig(), description="Throw-aware execution (--method throw).")
    controller: ControllerConfig = Field(ControllerConfig(), description="URScript export.")

    @model_validator(mode="after")
    def _arm_defaults(self) -> RobotConfig:
        """The arm's speed limits and reach where the config does not set them."""
        arm = self.arm()
        if arm.name == "ur5e":
            return self
        if "start_joints_deg" not in self.placement.model_fields_set:
            pl = self.placement.model_copy(
                update={"start_joints_deg": tuple(arm.default_start_deg)}
            )
            object.__setattr__(self, "placement", pl)
        if "velocity_deg_s" not in self.limits.model_fields_set:
            lim = self.limits.model_copy(update={"velocity_deg_s": arm.speed_limit_deg_s})
            object.__setattr__(self, "limits", lim)
        ws_set = self.workspace.model_fields_set
        upd: dict[str, object] = {}
        k = arm.size
        if "max_reach_m" not in ws_set:
            upd["max_reach_m"] = arm.max_reach_m
        if "min_xyz" not in ws_set:
            upd["min_xyz"] = (-1.1 * k, -1.1 * k, 0.05)
        if "max_xyz" not in ws_set:
            upd["max_xyz"] = (1.1 * k, 1.1 * k, 1.3 * k)
        if upd:
            object.__setattr__(self, "workspace", self.workspace.model_copy(update=upd))
        return self

    @model_validator(mode="after")
    def _within_arm(self) -> RobotConfig:
        """A config may lower the arm's limits, never raise them (:mod:`mimic.robot.limits`)."""
        check_config_within_arm(self)
        return self

    def arm(self) -> Arm:
        """The configured arm (``[robot] arm``)."""
        return ARMS[self.robot.arm]

    def start_joints(self) -> np.ndarray:
        """The start joint configuration (rad)."""
        return np.deg2rad(self.placement.start_joints_deg)

    def start_pose(self) -> np.ndarray:
        """Start TCP pose [4, 4] in the base frame (explicit keys, else FK of the start joints)."""
        t = self.arm().fk(self.start_joints(), tool=self.tool.matrix())
        p = self.placement
        if p.start_position is not None:
            t[:3, 3] = p.start_position
        if p.start_rpy_deg is not None:
            from scipy.spatial.transform import Rotation  # here: the settings load no SciPy

            t[:3, :3] = Rotation.from_euler("xyz", p.start_rpy_deg, degrees=True).as_matrix()
        return t


def load_robot_config(path: str | os.PathLike[str] | None) -> RobotConfig:
    """Read a robot TOML config (None: defaults); errors name the file and key."""
    return load_toml_model(path, RobotConfig)

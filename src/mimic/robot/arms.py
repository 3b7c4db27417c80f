"""The robot arm as a value: the UR e-Series (UR3e, UR5e, UR10e, UR16e).

An :class:`Arm` carries what the planner and the simulation need of one model: joint names,
published DH parameters (standard convention, Universal Robots' "DH parameters for calculations
of kinematics and dynamics"), link masses and centres of mass (same source), joint position and
speed limits and rated joint torques (the e-Series user manuals), and the geometry of the
collision capsules and inertia cylinders (approximations of the housings). FK, Jacobian, the
eight closed-form IK branches and the singularity measures are :mod:`mimic.robot.ur5e`'s, which
hold for every arm of the family (the same alpha pattern, d2 = d3 = 0) given its DH parameters.

``[robot] arm = "ur10e"`` in robot.toml selects one (:meth:`mimic.robot.config.RobotConfig.arm`);
the limits that the config does not set explicitly come from the arm.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from mimic.robot import ur5e

_PI2 = np.pi / 2
_ALPHA = (_PI2, 0.0, 0.0, _PI2, -_PI2, 0.0)


@dataclass(frozen=True)
class Arm:
    """One arm model (see the module docstring)."""

    name: str
    dh_a: tuple[float, ...]
    dh_d: tuple[float, ...]
    link_masses: tuple[float, ...]  # kg, links 1..6
    link_coms: tuple[tuple[float, float, float], ...]  # m, each in its DH frame i
    speed_limit_deg_s: tuple[float, ...]
    rated_torque: tuple[float, ...]  # N m
    reach_m: float  # published reach (flange centre from the base axis, roughly)
    shoulder_offset: float  # m, the upper arm's offset along the joint-2 axis (capsules)
    #: Start joints (deg) when robot.toml sets none: the UR5e's (36, -60, 108, 120, 90, 0) where
    #: they keep the clearances on this arm, else the nearest ones that do (a search keeping
    #: table >= 8 cm, self >= 3 cm, the singularity margins and the gripper pointing forward).
    default_start_deg: tuple[float, ...] = (36.0, -60.0, 108.0, 120.0, 90.0, 0.0)
    dh_alpha: tuple[float, ...] = _ALPHA
    joint_names: tuple[str, ...] = ur5e.JOINT_NAMES
    position_lower_deg: tuple[float, ...] = (-360.0, -360.0, -180.0, -360.0, -360.0, -360.0)
    position_upper_deg: tuple[float, ...] = (360.0, 360.0, 180.0, 360.0, 360.0, 360.0)
    #: Joint acceleration ceiling (deg/s^2). UR publishes no joint acceleration limit; 40 rad/s^2
    #: (2292 deg/s^2) is the most UR's RTDE client library lets a movej / speedj ask for, so no
    #: robot.toml may go past it (mimic's planning default is 300 deg/s^2, far below).
    acceleration_limit_deg_s2: tuple[float, ...] = (float(np.rad2deg(40.0)),) * 6
    #: TCP speed ceiling (m/s): the most UR's safety system lets the tool speed limit be set to.
    tool_speed_limit: float = 5.0
    #: Control rate of the e-Series controller (Hz): servoj's ``t`` is at least one period.
    control_rate_hz: float = 500.0

    @cached_property
    def dh(self) -> ur5e.DH:
        return ur5e.DH(self.dh_a, self.dh_d, self.dh_alpha)

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def size(self) -> float:
        """Length of upper arm + forearm relative to the UR5e's (scales the housings)."""
        return (abs(self.dh_a[1]) + abs(self.dh_a[2])) / (abs(ur5e.DH_A[1]) + abs(ur5e.DH_A[2]))

    @property
    def forearm_offset(self) -> float:
        """The forearm's offset along the joint-3 axis (capsules; the UR5e's 0.007 m scaled)."""
        return 0.007 * self.dh_d[3] / ur5e.DH_D[3]

    @property
    def max_reach_m(self) -> float:
        """Workspace bound on the wrist centre's distance from the shoulder: 99 % of upper arm +
        forearm (the UR5e's 0.81 m of 0.817 m), off the stretched (elbow-singular) limit."""
        return 0.991 * (abs(self.dh_a[1]) + abs(self.dh_a[2]))

    def fk(self, q: np.ndarray, tool: np.ndarray | None = None) -> np.ndarray:
        return ur5e.fk(q, tool=tool, dh=self.dh)

    def link_frames(self, q: np.ndarray) -> np.ndarray:
        return ur5e.link_frames(q, dh=self.dh)

    def jacobian(self, q: np.ndarray, tool: np.ndarray | None = None) -> np.ndarray:
        return ur5e.jacobian(q, tool=tool, dh=self.dh)

    def ik_all(
        self, pose: np.ndarray, q6_free: float | np.ndarray = 0.0, return_reasons: bool = False
    ) -> tuple[np.ndarray, ...]:
        return ur5e.ik_all(pose, q6_free=q6_free, return_reasons=return_reasons, dh=self.dh)

    def ik(self, pose: np.ndarray, tool: np.ndarray | None = None) -> np.ndarray:
        return ur5e.ik(pose, tool=tool, dh=self.dh)

    def singularity_measures(self, q: np.ndarray) -> dict[str, np.ndarray]:
        return ur5e.singularity_measures(q, dh=self.dh)


#: Published UR e-Series parameters. DH, masses and centres of mass: Universal Robots, "DH
#: parameters for calculations of kinematics and dynamics"; speeds, torques and reach: the
#: e-Series user manuals (as in Universal_Robots_ROS2_Description's joint_limits.yaml); the
#: shoulder offsets: ur_description's "measured from model".
UR3E = Arm(
    name="ur3e",
    dh_a=(0.0, -0.24355, -0.2132, 0.0, 0.0, 0.0),
    dh_d=(0.15185, 0.0, 0.0, 0.13105, 0.08535, 0.0921),
    link_masses=(1.98, 3.4445, 1.437, 0.871, 0.805, 0.261),
    link_coms=(
        (0.0, -0.02, 0.0),
        (0.13, 0.0, 0.1157),
        (0.05, 0.0, 0.0238),
        (0.0, 0.0, 0.01),
        (0.0, 0.0, 0.01),
        (0.0, 0.0, -0.02),
    ),
    speed_limit_deg_s=(180.0, 180.0, 180.0, 360.0, 360.0, 360.0),
    rated_torque=(56.0, 56.0, 28.0, 12.0, 12.0, 12.0),
    reach_m=0.5,
    shoulder_offset=0.120,
    default_start_deg=(46.0, -62.0, 109.0, 123.0, 49.0, 0.0),
)
UR5E = Arm(
    name="ur5e",
    dh_a=ur5e.DH_A,
    dh_d=ur5e.DH_D,
    link_masses=ur5e.LINK_MASSES,
    link_coms=ur5e.LINK_COMS,
    speed_limit_deg_s=(180.0,) * 6,
    rated_torque=(150.0, 150.0, 150.0, 28.0, 28.0, 28.0),
    reach_m=0.85,
    shoulder_offset=0.138,
)
UR10E = Arm(
    name="ur10e",
    dh_a=(0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0),
    dh_d=(0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655),
    link_masses=(7.369, 13.051, 3.989, 2.1, 1.98, 0.615),
    link_coms=(
        (0.021, 0.0, 0.027),
        (0.38, 0.0, 0.158),
        (0.24, 0.0, 0.068),
        (0.0, 0.007, 0.018),
        (0.0, 0.007, 0.018),
        (0.0, 0.0, -0.026),
    ),
    speed_limit_deg_s=(120.0, 120.0, 180.0, 180.0, 180.0, 180.0),
    rated_torque=(330.0, 330.0, 150.0, 56.0, 56.0, 56.0),
    reach_m=1.3,
    shoulder_offset=0.1762,
)
UR16E = Arm(
    name="ur16e",
    dh_a=(0.0, -0.4784, -0.36, 0.0, 0.0, 0.0),
    dh_d=(0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655),
    link_masses=(7.369, 10.45, 4.321, 2.18, 2.033, 0.907),
    link_coms=(
        (0.0, -0.016, 0.030),
        (0.302, 0.0, 0.160),
        (0.194, 0.0, 0.065),
        (0.0, -0.009, 0.011),
        (0.0, 0.018, 0.012),
        (0.0, 0.0, -0.044),
    ),
    speed_limit_deg_s=(120.0, 120.0, 180.0, 180.0, 180.0, 180.0),
    rated_torque=(330.0, 330.0, 150.0, 54.0, 54.0, 54.0),
    reach_m=0.9,
    shoulder_offset=0.176,
    default_start_deg=(29.0, -62.0, 89.0, 116.0, 86.0, 0.0),
)

#: The arms ``[robot] arm`` names.
ARMS: dict[str, Arm] = {a.name: a for a in (UR3E, UR5E, UR10E, UR16E)}


def get_arm(name: str) -> Arm:
    """The arm called ``name`` (KeyError naming the known ones otherwise)."""
    try:
        return ARMS[name]
    except KeyError:
        raise KeyError(f"unknown arm {name!r} (known: {', '.join(ARMS)})") from None

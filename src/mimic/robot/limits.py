"""The arm's own limits bound every program mimic exports.

A robot.toml may LOWER the limits the planner works with (joint ranges, joint speeds and
accelerations, the TCP speed, the URScript controller's arguments) but never RAISE them past what
the configured arm (:mod:`mimic.robot.arms`, ``[robot] arm``) can do: a raised speed limit made
``mimic plan`` stream joints at 291 deg/s on a 180 deg/s UR5e, a raised joint range let a program
start with a 1116 deg base move, and ``movej(a=1000, v=1000)`` was written as given.

:func:`arm_limit_problems` is the one check. It runs when a robot config is validated (so
``mimic plan``, ``mimic place`` and every library caller of :class:`~mimic.robot.config.RobotConfig`
refuse such a file as a :class:`~mimic.errors.ConfigError` naming the key, the value and the
datasheet value), again right before anything is exported (a config changed in code after
validation), and in ``mimic sim-throw`` on the limits a TRAJ.json stores.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from mimic.errors import ConfigError
from mimic.robot.arms import Arm


# The checks read a config by the keys they need (``mimic.robot.config`` validates with them, so
# this module cannot import it): ``LimitsConfig``, ``ControllerConfig`` and ``RobotConfig`` are
# the classes that have these keys.
class LimitsConfig(Protocol):
    """The keys of ``[limits]`` the checks compare with the arm's datasheet."""

    @property
    def position_lower_deg(self) -> Sequence[float]: ...
    @property
    def position_upper_deg(self) -> Sequence[float]: ...
    @property
    def velocity_deg_s(self) -> Sequence[float]: ...
    @property
    def acceleration_deg_s2(self) -> Sequence[float]: ...
    @property
    def tool_speed(self) -> float: ...


class ControllerConfig(Protocol):
    """The keys of ``[controller]`` the URScript program passes to the arm."""

    @property
    def approach_speed_rad_s(self) -> float: ...
    @property
    def approach_acceleration_rad_s2(self) -> float: ...
    @property
    def stop_acceleration_rad_s2(self) -> float: ...
    @property
    def rate_hz(self) -> float: ...


class PlacementConfig(Protocol):
    """The key of ``[placement]`` the program's first movej goes to."""

    @property
    def start_joints_deg(self) -> Sequence[float]: ...


class RobotConfig(Protocol):
    """A whole robot config as the checks read it: its arm and three sections."""

    @property
    def limits(self) -> LimitsConfig: ...
    @property
    def controller(self) -> ControllerConfig: ...
    @property
    def placement(self) -> PlacementConfig: ...
    def arm(self) -> Arm: ...


#: Rounding slack of a comparison (a limit typed as rad/s and converted back, 1e-9 relative).
_SLACK = 1e-9


def _above(value: float, bound: float) -> bool:
    return value > bound + _SLACK * max(1.0, abs(bound))


def arm_title(arm: Arm) -> str:
    """The arm's name as Universal Robots writes it (``UR5e``)."""
    return arm.name[:-1].upper() + arm.name[-1:]


def _per_joint(
    key: str,
    values: Sequence[float],
    bounds: Sequence[float],
    unit: str,
    arm: Arm,
    low: bool,
    source: str = "datasheet",
    note: str = "",
) -> list[str]:
    """The problem of one per-joint key when a joint's value lies beyond the arm's ``bounds``
    (``low``: below them): the first such joint, its value and bound, and how many more."""
    bad = [
        j
        for j, (v, b) in enumerate(zip(values, bounds, strict=True))
        if (_above(-v, -b) if low else _above(v, b))
    ]
    if not bad:
        return []
    j = bad[0]
    n = len(bad) - 1
    more = f" (and {n} more joint{'s' if n > 1 else ''})" if n else ""
    side = "below" if low else "above"
    return [
        f"{key}[{j}] ({arm.joint_names[j]}) = {values[j]:g} {unit} is {side} the "
        f"{arm_title(arm)}'s {source} {bounds[j]:.6g} {unit}{note}{more}"
    ]


def arm_limit_problems(limits: LimitsConfig, arm: Arm, prefix: str = "limits") -> list[str]:
    """Every key of ``limits`` that raises a limit past the arm's own, as ``KEY = VALUE is above
    the ARM's datasheet BOUND`` (empty when the limits only lower the arm's)."""
    return [
        *_per_joint(
            f"{prefix}.position_lower_deg",
            limits.position_lower_deg,
            arm.position_lower_deg,
            "deg",
            arm,
            low=True,
        ),
        *_per_joint(
            f"{prefix}.position_upper_deg",
            limits.position_upper_deg,
            arm.position_upper_deg,
            "deg",
            arm,
            low=False,
        ),
        *_per_joint(
            f"{prefix}.velocity_deg_s",
            limits.velocity_deg_s,
            arm.speed_limit_deg_s,
            "deg/s",
            arm,
            low=False,
        ),
        *_per_joint(
            f"{prefix}.acceleration_deg_s2",
            limits.acceleration_deg_s2,
            arm.acceleration_limit_deg_s2,
            "deg/s^2",
            arm,
            low=False,
            source="ceiling",
            note=" (UR publishes none; 40 rad/s^2)",
        ),
        *(
            [
                f"{prefix}.tool_speed = {limits.tool_speed:g} m/s is above the "
                f"{arm_title(arm)}'s datasheet {arm.tool_speed_limit:g} m/s"
            ]
            if _above(limits.tool_speed, arm.tool_speed_limit)
            else []
        ),
    ]


def controller_problems(ctl: ControllerConfig, arm: Arm, prefix: str = "controller") -> list[str]:
    """The URScript arguments beyond the arm: ``movej`` speed / acceleration, ``stopj``
    deceleration, and the servoj period ``t`` = 1 / ``rate_hz`` shorter than one control cycle."""
    name = arm_title(arm)
    v_max = float(np.deg2rad(min(arm.speed_limit_deg_s)))
    a_max = float(np.deg2rad(min(arm.acceleration_limit_deg_s2)))
    checks = [
        ("approach_speed_rad_s", ctl.approach_speed_rad_s, v_max, "rad/s", "slowest joint speed"),
        (
            "approach_acceleration_rad_s2",
            ctl.approach_acceleration_rad_s2,
            a_max,
            "rad/s^2",
            "joint acceleration ceiling",
        ),
        (
            "stop_acceleration_rad_s2",
            ctl.stop_acceleration_rad_s2,
            a_max,
            "rad/s^2",
            "joint acceleration ceiling",
        ),
        ("rate_hz", ctl.rate_hz, arm.control_rate_hz, "Hz", "controller rate"),
    ]
    return [
        f"{prefix}.{key} = {value:g} {unit} is above the {name}'s {what} {bound:.4g} {unit}"
        for key, value, bound, unit, what in checks
        if _above(value, bound)
    ]


def start_problems(start_deg: Sequence[float], limits: LimitsConfig, arm: Arm) -> list[str]:
    """Start joints outside the configured joint ranges (the program's first movej goes there)."""
    out = []
    for j, q in enumerate(start_deg):
        lo, hi = limits.position_lower_deg[j], limits.position_upper_deg[j]
        if not lo <= q <= hi:
            out.append(
                f"placement.start_joints_deg[{j}] ({arm.joint_names[j]}) = {q:g} deg is outside "
                f"the joint range [{lo:g}, {hi:g}] deg"
            )
    return out


def check_config_within_arm(config: RobotConfig) -> None:
    """ConfigError naming every key of a :class:`~mimic.robot.config.RobotConfig` that raises a
    limit past its arm's datasheet, a controller argument beyond the arm, or a start outside the
    joint ranges. A robot config may lower the arm's limits, never raise them."""
    arm = config.arm()
    problems = [
        *arm_limit_problems(config.limits, arm),
        *controller_problems(config.controller, arm),
        *start_problems(config.placement.start_joints_deg, config.limits, arm),
    ]
    if problems:
        raise ConfigError(
            "; ".join(problems) + ": a robot config may lower the arm's limits, never raise them"
        )

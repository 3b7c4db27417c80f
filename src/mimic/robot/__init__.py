"""Robot execution: UR5e kinematics, Cartesian -> joint planning, timing, release trigger, export.

``plan_trajectory(plan, config, method)`` turns a :class:`mimic.plan.CartesianPlan` into a checked
:class:`JointTrajectory` (``retime`` / ``exact``: the human's path and timing; ``throw``:
:func:`mimic.robot.throw.plan_throw`, the bottle lands on the target); ``write_trajectory_json`` /
``write_urscript`` export it.

The names below load their module on first use (PEP 562), so that importing the settings
(:mod:`mimic.robot.config`, which ``mimic plan --help`` does to build its options) does not load
the planner and SciPy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mimic.lazy import lazy_getattr

#: public name -> the module that defines it
_EXPORTS = {
    "RobotConfig": "mimic.robot.config",
    "load_robot_config": "mimic.robot.config",
    "urscript": "mimic.robot.export",
    "verify": "mimic.robot.export",
    "write_trajectory_json": "mimic.robot.export",
    "write_urscript": "mimic.robot.export",
    "plan_trajectory": "mimic.robot.planner",
    "reference_throw": "mimic.robot.reference",
    "plan_throw": "mimic.robot.throw",
    "LimitExceeded": "mimic.robot.timing",
    "LimitReport": "mimic.robot.timing",
    "JointTrajectory": "mimic.robot.trajectory",
    "ReleaseTrigger": "mimic.robot.trigger",
}

if TYPE_CHECKING:
    from mimic.robot.config import RobotConfig, load_robot_config
    from mimic.robot.export import urscript, verify, write_trajectory_json, write_urscript
    from mimic.robot.planner import plan_trajectory
    from mimic.robot.reference import reference_throw
    from mimic.robot.throw import plan_throw
    from mimic.robot.timing import LimitExceeded, LimitReport
    from mimic.robot.trajectory import JointTrajectory
    from mimic.robot.trigger import ReleaseTrigger


__getattr__ = lazy_getattr(__name__, _EXPORTS)


__all__ = [
    "JointTrajectory",
    "LimitExceeded",
    "LimitReport",
    "ReleaseTrigger",
    "RobotConfig",
    "load_robot_config",
    "plan_throw",
    "plan_trajectory",
    "reference_throw",
    "urscript",
    "verify",
    "write_trajectory_json",
    "write_urscript",
]

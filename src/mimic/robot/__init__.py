"""Robot execution: UR5e kinematics, Cartesian -> joint planning, timing, release trigger, export.

``plan_trajectory(plan, config, method)`` turns a :class:`mimic.plan.CartesianPlan` into a checked
:class:`JointTrajectory` (``retime`` / ``exact``: the human's path and timing; ``throw``:
:func:`mimic.robot.throw.plan_throw`, the bottle lands on the target); ``write_trajectory_json`` /
``write_urscript`` export it.
"""

from mimic.robot.config import RobotConfig, load_robot_config
from mimic.robot.export import urscript, verify, write_trajectory_json, write_urscript
from mimic.robot.planner import plan_trajectory
from mimic.robot.reference import reference_throw
from mimic.robot.throw import plan_throw
from mimic.robot.timing import LimitExceeded, LimitReport
from mimic.robot.trajectory import JointTrajectory
from mimic.robot.trigger import ReleaseTrigger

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

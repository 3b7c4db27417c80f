"""The joint trajectory every planner returns and every exporter takes (TRAJ.json, URScript, a
ROS 2 bag): its own module, so that the Cartesian-plan planner (:mod:`mimic.robot.planner`) and
the throw planner (:mod:`mimic.robot.throw`) both import it and neither imports the other."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mimic.errors import PlanningError
from mimic.robot.config import RobotConfig
from mimic.robot.timing import Evaluator, LimitReport
from mimic.robot.traj_json import traj_document
from mimic.robot.trigger import ReleaseTrigger


@dataclass
class JointTrajectory:
    """A timed joint trajectory ready to export (ROS ``trajectory_msgs/JointTrajectory`` points)."""

    joint_names: tuple[str, ...]
    times: np.ndarray  # [M] s, time_from_start of the points
    positions: np.ndarray  # [M, 6] rad
    velocities: np.ndarray  # [M, 6] rad/s
    accelerations: np.ndarray  # [M, 6] rad/s^2
    duration: float  # s
    timing: str  # "retime" | "exact"
    release: ReleaseTrigger | None
    target: np.ndarray | None  # [3] robot base frame
    config: RobotConfig
    waypoint_times: np.ndarray  # [N] when each plan waypoint is reached
    waypoint_positions: np.ndarray  # [N, 6] joint state of each plan waypoint
    report: LimitReport
    notes: list[str] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    evaluate: Evaluator | None = field(default=None, repr=False)

    def sample(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """Positions (order 0), velocities (1) or accelerations (2) at times ``t``: [M, 6]."""
        if self.evaluate is None:
            raise PlanningError("this trajectory has no continuous-time representation")
        return self.evaluate(np.atleast_1d(np.asarray(t, dtype=np.float64)), order)

    def to_json(self) -> dict[str, Any]:
        """TRAJ.json content (the contract is in :mod:`mimic.robot.traj_json`)."""
        return traj_document(
            self.times,
            self.positions,
            self.velocities,
            self.accelerations,
            release=None if self.release is None else self.release.to_json(),
            target=self.target,
            timing=self.timing,
            robot_config=self.config.model_dump(mode="json"),
            extra={"duration": self.duration, "summary": self.summary, "notes": list(self.notes)},
        )

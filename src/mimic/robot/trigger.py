"""Release trigger (paper Section 5.4).

The release joint state is the joint configuration of the first waypoint whose release output
reaches the threshold (0.5). During execution the gripper opens as soon as EVERY joint is within
the tolerance (0.05 rad) of that state — so it opens slightly before the arm reaches the release
waypoint. The trigger time is found on the timed trajectory (dense samples, then bisection), and
the tool's Cartesian velocity there is ``J(q) qd`` (geometric Jacobian of the TCP).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.robot import ur5e
from mimic.robot.config import RobotConfig
from mimic.robot.ik_path import JointPath
from mimic.robot.timing import TimedTrajectory, dense_times


@dataclass
class ReleaseTrigger:
    """When and where the gripper opens."""

    waypoint: int  # first waypoint with release output >= threshold
    positions: np.ndarray  # [6] joint state of that waypoint (the trigger state)
    tolerance: float  # rad, every joint
    waypoint_time: float  # s, when the trajectory reaches the release waypoint
    time: float  # s, when every joint is first within tolerance (the gripper opens)
    tool_position: np.ndarray  # [3] TCP at ``time``, base frame
    tool_velocity: np.ndarray  # [3] TCP velocity at ``time``
    waypoint_tool_velocity: np.ndarray  # [3] TCP velocity at ``waypoint_time``
    max_joint_error: float  # rad, max |q(time) - positions| (<= tolerance)
    #: Gripper opening delay the trigger compensates (s): the trigger fires at ``time``, the
    #: gripper is open at ``open_time``; ``tool_position`` / ``tool_velocity`` are then those at
    #: ``open_time``. 0 for ``retime`` / ``exact`` (the paper's trigger).
    gripper_delay: float = 0.0

    @property
    def open_time(self) -> float:
        """When the gripper is open (the bottle leaves): trigger time + compensated delay."""
        return self.time + self.gripper_delay

    def to_json(self) -> dict:
        return {
            "gripper_delay": self.gripper_delay,
            "open_time": self.open_time,
            "positions": self.positions.tolist(),
            "tolerance": self.tolerance,
            "time": self.time,
            "waypoint": self.waypoint,
            "waypoint_time": self.waypoint_time,
            "tool_position": self.tool_position.tolist(),
            "tool_velocity": self.tool_velocity.tolist(),
            "waypoint_tool_velocity": self.waypoint_tool_velocity.tolist(),
            "speed": float(np.linalg.norm(self.tool_velocity)),
        }


def within(q: np.ndarray, target: np.ndarray, tolerance: float) -> np.ndarray:
    """True where every joint of ``q`` [M, 6] is within ``tolerance`` of ``target`` [6]."""
    return np.all(np.abs(np.asarray(q) - target) <= tolerance, axis=-1)


def tool_velocity(q: np.ndarray, qd: np.ndarray, tool: np.ndarray) -> np.ndarray:
    """TCP linear velocity ``J_v(q) qd`` [3] (or [M, 3])."""
    jac = ur5e.jacobian(q, tool=tool)
    return np.einsum("...ij,...j->...i", jac[..., :3, :], qd)


def find_release(
    release: np.ndarray,
    path: JointPath,
    traj: TimedTrajectory,
    config: RobotConfig,
) -> ReleaseTrigger | None:
    """The release trigger of a timed trajectory; None when the release output never reaches
    the threshold (the gripper stays closed)."""
    hit = np.flatnonzero(np.asarray(release) >= config.release.threshold)
    if len(hit) == 0:
        return None
    w = int(hit[0])
    q_rel = path.q[w]
    tol = config.release.tolerance
    tool = config.tool.matrix()
    t = dense_times(traj.duration, config.limits.check_rate_hz)
    t_w = float(traj.waypoint_times[w])
    inside = within(traj.evaluate(t, 0), q_rel, tol)
    if not inside.any():  # cannot happen for a trajectory through the waypoint; be safe
        t_trig = t_w
    else:
        k = int(np.argmax(inside))
        if k == 0:
            t_trig = 0.0
        else:  # bisection between the last sample outside and the first inside
            lo, hi = t[k - 1], t[k]
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if within(traj.evaluate(np.array([mid]), 0)[0], q_rel, tol):
                    hi = mid
                else:
                    lo = mid
            t_trig = float(hi)
    both = np.array([t_trig, t_w])
    q = traj.evaluate(both, 0)
    qd = traj.evaluate(both, 1)
    v = tool_velocity(q, qd, tool)
    tcp = ur5e.fk(q[0], tool=tool)[:3, 3]
    return ReleaseTrigger(
        waypoint=w,
        positions=q_rel.copy(),
        tolerance=tol,
        waypoint_time=t_w,
        time=t_trig,
        tool_position=tcp,
        tool_velocity=v[0],
        waypoint_tool_velocity=v[1],
        max_joint_error=float(np.abs(q[0] - q_rel).max()),
    )

"""Cartesian plan -> timed UR5e joint trajectory: placement, IK on one branch, timing, trigger."""

from __future__ import annotations

from typing import Any

import numpy as np

from mimic.errors import PlanningError
from mimic.plan import CartesianPlan
from mimic.robot.config import RobotConfig
from mimic.robot.ik_path import JointPath, solve_path
from mimic.robot.placement import PlacedPlan, place_plan
from mimic.robot.throw import plan_throw
from mimic.robot.timing import TimedTrajectory, exact, retime
from mimic.robot.trajectory import JointTrajectory
from mimic.robot.trigger import ReleaseTrigger, find_release

#: Rate of the points a ``retime`` trajectory is exported with (``exact`` exports its waypoints,
#: plus its braking tail at this rate).
POINT_RATE_HZ = 100.0


def _summary(
    timed: TimedTrajectory, path: JointPath, release: ReleaseTrigger | None, config: RobotConfig
) -> dict[str, Any]:
    rep = timed.report
    assert rep is not None
    out: dict[str, Any] = {
        "duration": timed.duration,
        "demonstrated_duration": timed.demonstrated_duration,
        "time_optimal_duration": timed.time_optimal_duration,
        "time_scale": timed.scale,
        "peak_velocity": rep.peak_velocity.tolist(),
        "velocity_limit": config.limits.velocity.tolist(),
        "peak_velocity_ratio": rep.velocity_ratio,
        "peak_acceleration": rep.peak_acceleration.tolist(),
        "acceleration_limit": config.limits.acceleration.tolist(),
        "peak_acceleration_ratio": rep.acceleration_ratio,
        "ik_branch": path.branch,
        "min_singularity": path.singularity,
        "waypoints": int(len(path.q)),
    }
    if release is not None:
        out["release_time"] = release.time
        out["release_speed"] = float(np.linalg.norm(release.tool_velocity))
    return out


def plan_trajectory(
    plan: CartesianPlan,
    config: RobotConfig | None = None,
    method: str | None = None,
    scale_to_fit: bool | None = None,
    **throw_options: Any,
) -> JointTrajectory:
    """Turn a Cartesian plan into a checked, timed UR5e joint trajectory.

    ``method`` ("retime" | "exact" | "throw") and ``scale_to_fit`` default to ``config.timing``;
    ``throw`` goes to :func:`mimic.robot.throw.plan_throw` with ``throw_options`` (``drag_k``,
    ``object_offset``, ``dataset``). Raises
    :class:`~mimic.errors.PlanningError` (naming waypoint and reason) for a plan the arm cannot
    execute safely; :class:`~mimic.robot.timing.LimitExceeded` carries the slow-down that fits.
    """
    config = config or RobotConfig()
    method = method or config.timing.method
    if method == "throw":
        return plan_throw(plan, config, **throw_options)
    placed: PlacedPlan = place_plan(plan, config)
    path = solve_path(placed, config)
    if method == "retime":
        timed = retime(path, config)
    elif method == "exact":
        timed = exact(path, config, scale_to_fit=scale_to_fit)
    else:
        raise PlanningError(f"unknown timing method {method!r} (use 'retime', 'exact' or 'throw')")
    release = find_release(placed.release, path, timed, config)
    notes = list(timed.notes)
    if release is None:
        notes.append(
            f"the release output never exceeds {config.release.threshold}: the gripper stays closed"
        )
    if method == "exact":  # the waypoints, then the braking tail (if any) to rest
        times = timed.waypoint_times.copy()
        if timed.duration > times[-1] + 1e-9:
            n_tail = max(int(np.ceil((timed.duration - times[-1]) * POINT_RATE_HZ)), 1)
            tail = np.linspace(times[-1], timed.duration, n_tail + 1)[1:]
            times = np.concatenate([times, tail])
    else:
        n = max(int(np.ceil(timed.duration * POINT_RATE_HZ - 1e-9)), 1)
        times = np.linspace(0.0, timed.duration, n + 1)
    traj = JointTrajectory(
        joint_names=config.arm().joint_names,
        times=times,
        positions=timed.evaluate(times, 0),
        velocities=timed.evaluate(times, 1),
        accelerations=timed.evaluate(times, 2),
        duration=timed.duration,
        timing=method,
        release=release,
        target=placed.target,
        config=config,
        waypoint_times=timed.waypoint_times.copy(),
        waypoint_positions=path.q.copy(),
        report=timed.report,  # type: ignore[arg-type]
        notes=notes,
        summary=_summary(timed, path, release, config),
        evaluate=timed.evaluate,
    )
    return traj

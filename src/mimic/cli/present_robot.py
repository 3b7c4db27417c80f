"""What ``mimic plan`` and ``mimic sim-throw`` print, rendered from what the libraries return.

``mimic plan``: the planned trajectory's duration and timing, peak joint speed and acceleration
against the limits, the release, the drag model's predicted landing and the planner's notes.
``mimic sim-throw``: tracking, release, landing and miss of the simulated throw (lines with rich
markup), and why a throw is no valid throw (:func:`throw_failures`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from mimic.robot.ur5e import JOINT_NAMES


def describe_trajectory(traj: Any, source: object, n_waypoints: int, limits: Any) -> list[str]:
    """The report of trajectory ``traj`` planned from ``n_waypoints`` of plan ``source`` under
    joint ``limits`` (a LimitsConfig)."""
    s, rep = traj.summary, traj.report
    lines = []
    opt = s["time_optimal_duration"]
    lines.append(
        f"{source}: {n_waypoints} waypoints -> {traj.timing} trajectory of "
        f"{traj.duration:.3f} s (demonstrated {s['demonstrated_duration']:.3f} s"
        + (f", time-optimal {opt:.3f} s" if opt is not None else "")
        + (f", time scale x{s['time_scale']:.3f}" if s["time_scale"] != 1.0 else "")
        + ")"
    )
    jv, ja = rep.velocity_joint, rep.acceleration_joint
    lines.append(
        f"peak joint speed {rep.peak_velocity[jv]:.2f} rad/s on {JOINT_NAMES[jv]} "
        f"(limit {limits.velocity[jv]:.2f}, {100 * rep.velocity_ratio:.0f}%); peak "
        f"acceleration {rep.peak_acceleration[ja]:.1f} rad/s^2 on {JOINT_NAMES[ja]} "
        f"(limit {limits.acceleration[ja]:.1f}, {100 * rep.acceleration_ratio:.0f}%)"
    )
    r = traj.release
    if r is not None and traj.timing == "throw":
        v = r.tool_velocity
        lines.append(
            f"release: trigger fires at t = {r.time:.3f} s (every joint within "
            f"{r.tolerance:.4f} rad of its trigger state), gripper open at {r.open_time:.3f} s "
            f"(compensated delay {r.gripper_delay * 1000:.0f} ms); bottle at "
            f"({r.tool_position[0]:+.3f}, {r.tool_position[1]:+.3f}, {r.tool_position[2]:+.3f}) "
            f"m, {float(np.linalg.norm(v)):.2f} m/s at {s['release_elevation_deg']:.0f} deg "
            f"elevation; {s['release_offset_m']:.3f} m from the plan's release point, tool "
            f"tilted {s['release_tilt_deg']:.0f} deg, joints at "
            f"{100 * s['release_joint_speed_ratio']:.0f}% of their speed limit"
        )
        land = np.asarray(s["predicted_landing"])
        lines.append(
            f"drag model (k = {s['drag_k']:.4f} 1/m, {s['drag_source']}): lands at "
            f"({land[0]:+.3f}, {land[1]:+.3f}, {land[2]:+.3f}) m, "
            f"{1000 * float(np.hypot(*(land[:2] - traj.target[:2]))):.1f} mm from the target"
        )
    elif r is not None:
        v = r.tool_velocity
        lines.append(
            f"release: gripper opens at t = {r.time:.3f} s (waypoint {r.waypoint} reached at "
            f"{r.waypoint_time:.3f} s), tool speed {float(np.linalg.norm(v)):.2f} m/s, velocity "
            f"({v[0]:+.2f}, {v[1]:+.2f}, {v[2]:+.2f}) m/s at ({r.tool_position[0]:+.3f}, "
            f"{r.tool_position[1]:+.3f}, {r.tool_position[2]:+.3f}) m"
        )
    lines += [f"note: {note}" for note in traj.notes]
    return lines


def _vec(v: list[float] | None, unit: str = "m") -> str:
    return "-" if v is None else "(" + ", ".join(f"{x:+.3f}" for x in v) + f") {unit}"


def describe_throw(result: Any) -> list[str]:
    """Tracking, release, landing and miss, and the simulation's speed, of a ThrowResult."""
    lines = [
        f"tracking error: rms {max(result.tracking_rms):.2e} rad, max "
        f"{max(result.tracking_max):.2e} rad (worst joint), "
        f"TCP max {result.tcp_tracking_max * 1000:.2f} mm"
    ]
    if result.torque_saturated_steps:
        lines.append(
            f"[yellow]joint torques hit the UR5e's rated limits in "
            f"{result.torque_saturated_steps} control steps[/]"
        )
    if not result.released:
        lines.append(
            "[yellow]release trigger never fired[/]: the arm never came within "
            "the trigger tolerance of the release joint state; the bottle stayed in the gripper"
        )
    else:
        planned = result.planned_release_time
        lines.append(
            f"release: trigger at t = {result.trigger_time:.3f} s, gripper open at "
            f"{result.release_time:.3f} s"
            + ("" if planned is None else f" (planned {planned:.3f} s)")
            + f", tool velocity {_vec(result.release_tool_velocity, 'm/s')}"
        )
        if result.landing_point is None:
            lines.append(f"[yellow]bottle did not reach the target plane ({result.outcome})[/]")
        else:
            lines.append(
                f"landing point: {_vec(result.landing_point)} after {result.flight_time:.3f} s "
                f"({'target plane' if result.outcome == 'plane' else result.outcome})"
            )
            if result.miss_distance is not None:
                lines.append(
                    f"target {_vec(result.target)}: miss {result.miss_distance:.3f} m "
                    f"(dx {result.miss_vector[0]:+.3f}, dy {result.miss_vector[1]:+.3f})"
                )
    lines.append(
        f"simulated {result.sim_seconds:.2f} s in {result.wall_seconds:.2f} s wall "
        f"({result.realtime_factor:.1f}x real time)"
    )
    if result.video:
        lines.append(f"video: {result.video}")
    return lines


def throw_failures(result: Any) -> list[str]:
    """Why the throw is not a valid one (torques saturated, trigger never fired); [] if it is."""
    failed = []
    if result.torque_saturated_steps:
        failed.append(
            f"joint torques saturated in {result.torque_saturated_steps} control steps (the arm "
            "cannot follow this trajectory)"
        )
    if not result.released:
        failed.append("the release trigger never fired (the bottle stayed in the gripper)")
    return failed

"""What ``mimic sim-throw`` reports about a simulated throw (lines with rich markup: the CLI prints
them) and when the throw is no valid throw (:func:`failures`)."""

from __future__ import annotations

from typing import Any

from mimic.robot.traj_json import TrajFile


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


def failures(result: Any) -> list[str]:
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


def check_throw_inputs(delay_s: float, jitter_s: float) -> None:
    """MimicError unless the gripper's opening delay and jitter lie in [0, 1] s."""
    from mimic.errors import MimicError

    if not (0 <= delay_s <= 1.0 and 0 <= jitter_s <= 1.0):
        raise MimicError("--gripper-delay and --gripper-jitter must lie in [0, 1] s")


def check_throwable(trajectory: TrajFile, source: object) -> None:
    """MimicError when a loaded trajectory has no release trigger: nothing to throw."""
    from mimic.errors import MimicError

    if trajectory.release.positions is None:
        raise MimicError(f"{source}: has no release trigger (release is empty): nothing to throw")

"""What ``mimic plan`` reports about a planned trajectory, as plain lines (the CLI prints them):
duration and timing, peak joint speed and acceleration against the limits, the release, the drag
model's predicted landing, the planner's notes."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import MimicError
from mimic.robot.ballistics import fly_to_plane
from mimic.robot.release_physics import resolve_physics
from mimic.robot.ur5e import JOINT_NAMES

#: ``mimic plan --method``: the timings a plan can be given.
METHODS = ("retime", "exact", "throw")


def check_method(method: str | None) -> None:
    """MimicError unless ``method`` is None (the config's) or one of METHODS."""
    if method is not None and method not in METHODS:
        raise MimicError(f"--method must be 'retime', 'exact' or 'throw', not {method!r}")


def default_method(method: str | None, config: Any, plan: Any) -> str:
    """``mimic plan``'s method: ``--method``, else the config's ``timing.method`` when the config
    file sets it, else ``throw`` for a plan with a target (the one that lands on it) and
    ``retime`` for one without."""
    if method is not None:
        return method
    if "method" in config.timing.model_fields_set:
        return str(config.timing.method)
    target = getattr(plan, "target", None)
    return "throw" if target is not None and np.all(np.isfinite(target)) else "retime"


def predict_landing(
    traj: Any,
    config: Any,
    *,
    drag_k: float | None = None,
    dataset: str | os.PathLike[str] | None = None,
) -> None:
    """Where the drag model lands a ``retime`` / ``exact`` trajectory's planned release (tool
    point, the dataset's or the default drag): ``predicted_landing`` and ``predicted_miss`` in
    its summary and a note, so the paper's methods say how far they miss."""
    r = traj.release
    if r is None or traj.target is None:
        return
    phys = resolve_physics(config, drag_k, None, dataset)
    state = np.concatenate([r.tool_position, r.tool_velocity])[None]
    land, _ = fly_to_plane(state, phys.drag_k, float(traj.target[2]), config.throw.gravity)
    if not np.all(np.isfinite(land)):
        traj.notes.append("predicted landing: the released bottle never comes down to the target")
        return
    miss = float(np.hypot(*(land[0, :2] - traj.target[:2])))
    traj.summary["predicted_landing"] = land[0].tolist()
    traj.summary["predicted_miss"] = miss
    traj.summary["drag_k"] = phys.drag_k
    traj.summary["drag_source"] = phys.drag_source
    traj.notes.append(
        f"predicted miss {miss:.3f} m: the drag model (k = {phys.drag_k:.4f} 1/m, "
        f"{phys.drag_source}) lands the planned release at ({land[0, 0]:+.3f}, "
        f"{land[0, 1]:+.3f}, {land[0, 2]:+.3f}) m, base frame; {traj.timing} copies the human's "
        "timing, which the arm cannot follow fast enough; --method throw lands on the target"
    )


def check_outputs(out: str | os.PathLike[str], urscript: str | os.PathLike[str] | None) -> None:
    """Before any work: each output must be writable, and TRAJ.json and URScript two files."""
    from mimic.io_utils import check_output_file

    for path in (out, urscript):
        if path is not None:
            check_output_file(path)
    if urscript is not None and Path(urscript).resolve() == Path(out).resolve():
        raise MimicError(f"{out}: --out and --urscript are the same file")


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

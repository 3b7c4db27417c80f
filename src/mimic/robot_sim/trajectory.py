"""A TRAJ.json (``mimic plan``'s output, read by :func:`mimic.robot.traj_json.read_traj_json`),
checked against the limits a real arm has and interpolated the way a joint-streaming controller
does: a cubic Hermite spline through the points' positions and velocities (C1; accelerations are
its derivative)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation

from mimic.errors import MimicError
from mimic.robot import ur5e
from mimic.robot.config import TRIGGER_TOLERANCE_RAD
from mimic.robot.traj_json import TrajFile, TrajFileError, read_traj_json, traj_document
from mimic.robot.trigger import first_instant_within, tool_velocity

#: Slack on the limit checks: the planner holds the limits on its dense grid, the Hermite
#: interpolation of the exported points may overshoot them very slightly.
LIMIT_SLACK = 1.05
#: Sampling rate of the trigger search of :func:`trajectory_dict` (Hz), before bisection.
TRIGGER_RATE_HZ = 1000.0


class SimulationError(MimicError):
    """A trajectory cannot be simulated (bad TRAJ.json, no renderer, ...): names file and reason."""


def load_trajectory(traj: dict[str, Any] | str | os.PathLike[str]) -> TrajFile:
    """Read a TRAJ.json (a path or the already-loaded dict) and check it can be simulated: its
    format (:func:`mimic.robot.traj_json.read_traj_json`), its stored limits and the UR5e's own
    (:func:`check_limits`). Raises :class:`SimulationError` naming the file and the reason."""
    try:
        f = read_traj_json(traj)
    except TrajFileError as exc:
        raise SimulationError(str(exc)) from None
    try:
        limits = f.robot_config.get("limits")
        check_limits(f.times, f.positions, f.velocities, f.accelerations, limits, f.arm)
    except (KeyError, TypeError, ValueError) as exc:
        reason = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
        raise SimulationError(
            f"{f.source}: not a usable mimic joint trajectory ({reason})"
        ) from None
    return f


def check_limits(
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray | None,
    limits: dict[str, Any] | None,
    arm: str = "ur5e",
) -> None:
    """ValueError when the trajectory breaks the limits stored in its TRAJ.json
    (``robot_config.limits``, as ``mimic plan`` wrote them) or the arm's own (joint ranges,
    speeds); stored limits above the arm's are refused first (:mod:`mimic.robot.limits`, the
    check ``mimic plan`` runs on a robot.toml): a re-timed or hand-edited file is refused
    instead of being "tracked" by a simulated arm that no real one could follow. Velocities are
    checked at the points and densely on the interpolant, accelerations at the points and
    between them (the velocity change per interval)."""
    from pydantic import ValidationError

    from mimic.robot.config import LimitsConfig

    stored = None
    if limits:
        try:
            stored = LimitsConfig.model_validate(limits)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"])
            raise ValueError(f"robot_config.limits are invalid ({where}: {first['msg']})") from None
    from mimic.robot.arms import get_arm
    from mimic.robot.limits import arm_limit_problems

    model = get_arm(arm)
    if stored is not None:  # the same check as a robot.toml's (mimic plan)
        raised = arm_limit_problems(stored, model, prefix="robot_config.limits")
        if raised:
            raise ValueError("; ".join(raised) + ": no real arm follows them (re-plan it)")
    names = model.joint_names
    lower = np.radians(model.position_lower_deg)
    upper = np.radians(model.position_upper_deg)
    own = f"the {model.name.upper()}'s own"
    bounds = [(own, lower, upper)]
    if stored is not None:
        bounds.append(("the stored", stored.lower, stored.upper))
    for which, lo, hi in bounds:
        out = (positions < lo - 1e-6) | (positions > hi + 1e-6)
        if out.any():
            i, j = (int(v[0]) for v in np.nonzero(out))
            raise ValueError(
                f"point {i}: {names[j]} at {positions[i, j]:.3f} rad is outside {which} joint "
                f"range [{lo[j]:.3f}, {hi[j]:.3f}] rad"
            )
    n = int(min(max(times[-1], 0.0) * 1000.0, 200_000)) + 2
    grid = np.linspace(0.0, times[-1], n)
    dense = np.abs(CubicHermiteSpline(times, positions, velocities, axis=0)(grid, 1)).max(axis=0)
    peak_v = np.maximum(np.abs(velocities).max(axis=0), dense)
    v_limits = [(own, np.radians(model.speed_limit_deg_s))]
    if stored is not None:
        v_limits.insert(0, ("the stored", stored.velocity))
    for which, limit in v_limits:
        ratio = peak_v / limit
        if ratio.max() > LIMIT_SLACK:
            j = int(np.argmax(ratio))
            raise ValueError(
                f"{names[j]} reaches {peak_v[j]:.2f} rad/s, x{ratio[j]:.2f} {which} velocity "
                f"limit of {limit[j]:.2f} rad/s: no real arm follows it (re-plan it with "
                "mimic plan)"
            )
    if stored is not None:
        mean_a = np.abs(np.diff(velocities, axis=0) / np.diff(times)[:, None]).max(axis=0)
        peak_a = (
            mean_a
            if accelerations is None
            else np.maximum(mean_a, np.abs(accelerations).max(axis=0))
        )
        ratio = peak_a / stored.acceleration
        if ratio.max() > LIMIT_SLACK:
            j = int(np.argmax(ratio))
            raise ValueError(
                f"{names[j]} reaches {peak_a[j]:.2f} rad/s^2, x{ratio[j]:.2f} the stored "
                f"acceleration limit of {stored.acceleration[j]:.2f} rad/s^2 (re-plan it with "
                "mimic plan)"
            )


def trajectory_dict(
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray | None = None,
    *,
    release_index: int | None = None,
    tolerance: float = TRIGGER_TOLERANCE_RAD,
    target: np.ndarray | None = None,
    tool: np.ndarray | None = None,
    timing: str = "exact",
) -> dict[str, Any]:
    """A TRAJ.json dict (:func:`mimic.robot.traj_json.traj_document`) from a sampled joint
    trajectory, for tests and hand-made throws.

    The release trigger is the joint state at ``release_index``; its ``time`` is when the cubic
    Hermite interpolant of the points first comes within ``tolerance`` of it
    (:func:`mimic.robot.trigger.first_instant_within`, as ``mimic plan`` finds it), with the tool
    position and velocity there (``ur5e.fk`` / ``ur5e.jacobian``).
    """
    times = np.asarray(times, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64)
    velocities = np.asarray(velocities, dtype=np.float64)
    release = None
    tool_m = np.eye(4) if tool is None else np.asarray(tool, dtype=np.float64)
    if release_index is not None:
        q_rel = positions[release_index]
        spline = CubicHermiteSpline(times, positions, velocities, axis=0)
        t_trig = first_instant_within(spline, float(times[-1]), q_rel, tolerance, TRIGGER_RATE_HZ)
        if t_trig is None:
            t_trig = float(times[release_index])
        q, qd = spline(t_trig), spline(t_trig, 1)
        release = {
            "positions": q_rel.tolist(),
            "tolerance": tolerance,
            "time": t_trig,
            "waypoint": int(release_index),
            "waypoint_time": float(times[release_index]),
            "tool_position": ur5e.fk(q, tool_m)[:3, 3].tolist(),
            "tool_velocity": tool_velocity(q, qd, tool_m).tolist(),
        }
    rpy = Rotation.from_matrix(tool_m[:3, :3]).as_euler("xyz", degrees=True)
    return traj_document(
        times,
        positions,
        velocities,
        accelerations,
        release=release,
        target=target,
        timing=timing,
        robot_config={"tool": {"offset": tool_m[:3, 3].tolist(), "rpy_deg": rpy.tolist()}},
    )

"""TRAJ.json: the joint trajectory of one throw, as ``mimic plan`` writes it and the simulator, a
robot driver or a person reads it. This module is its only writer and reader.

Contract (format ``mimic-joint-trajectory``, version 1). One JSON object:

- ``format``: ``"mimic-joint-trajectory"``; ``version``: 1 (a reader refuses other versions).
- ``joint_names``: the six UR5e joints in ROS order (``mimic.robot.ur5e.JOINT_NAMES``).
- ``points``: at least two ROS ``trajectory_msgs/JointTrajectoryPoint`` dicts, robot base frame:
  ``positions`` [6] rad, ``velocities`` [6] rad/s, ``accelerations`` [6] rad/s^2 (optional) and
  ``time_from_start`` ``{"sec": int, "nanosec": int}`` with ``0 <= nanosec < 1e9``, from 0 and
  strictly increasing, at most :data:`MAX_DURATION_S` long with points at most
  :data:`MAX_POINT_GAP_S` apart; at most :data:`MAX_POINTS` points in a file of at most
  :data:`MAX_FILE_BYTES` (both checked before any array is built). Times are stamped by
  :func:`to_stamp` (seconds rounded to the nearest nanosecond, once) and read back by
  :func:`from_stamp`; a plain number of seconds is accepted on reading.
- ``release``: the gripper trigger (:class:`mimic.robot.trigger.ReleaseTrigger`), or null when the
  gripper never opens: ``positions`` [6] the trigger joint state, ``tolerance`` rad (the gripper
  opens when every joint is within it of ``positions``), ``time`` s when the planned trajectory
  first comes within it (:func:`mimic.robot.trigger.first_instant_within`), ``open_time`` s when
  the gripper is open (``time`` + the compensated ``gripper_delay``), ``waypoint`` /
  ``waypoint_time`` the plan's release waypoint and when it is reached, ``tool_position`` [3] and
  ``tool_velocity`` [3] of the TCP at release (base frame), ``speed``.
- ``target``: [3] the commanded landing point (base frame) or null; ``timing``: the timing method
  (``retime``, ``exact``, ``throw``); ``robot_config``: the robot configuration it was planned with
  (``RobotConfig.model_dump()``: at least ``tool``, usually ``limits``); optional ``duration``,
  ``summary`` and ``notes`` (informational).

Readers ignore keys they do not know, so a later minor addition stays readable.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation

from mimic.errors import MimicError
from mimic.io_utils import write_json_atomic
from mimic.robot import ur5e
from mimic.robot.config import TRIGGER_TOLERANCE_RAD, ToolConfig

TRAJ_FORMAT = "mimic-joint-trajectory"
TRAJ_VERSION = 1
#: A TRAJ.json is a throw: at most this long, with points at most this far apart; checked before
#: anything sizes arrays by the duration (a 1e6 s jump would be 10^9 simulation steps).
MAX_DURATION_S = 120.0
MAX_POINT_GAP_S = 5.0
#: Size bounds checked before parsing: a throw of :data:`MAX_DURATION_S` sampled at 400 Hz has
#: 48 000 points (mimic writes ~100 Hz, ~720 bytes a point); a 3e6-point file asked for more
#: than 3 GB of memory in ``json.loads`` and the arrays after it.
MAX_POINTS = 50_000
MAX_FILE_BYTES = 64 * 2**20
NANOSECONDS = 1_000_000_000


class TrajFileError(MimicError):
    """A TRAJ.json that is not a usable mimic joint trajectory; the message names file and why."""


def to_stamp(seconds: float) -> dict[str, int]:
    """ROS ``{sec, nanosec}`` of a time in seconds, rounded to the nearest nanosecond."""
    ns = int(round(float(seconds) * NANOSECONDS))
    sec, nsec = divmod(ns, NANOSECONDS)
    return {"sec": int(sec), "nanosec": int(nsec)}


def from_stamp(value: Any) -> float:
    """Seconds of a ``time_from_start``: ROS ``{sec, nanosec}`` or a plain number of seconds."""
    if isinstance(value, dict):
        sec, nsec = value.get("sec", 0), value.get("nanosec", 0)
        for name, v in (("sec", sec), ("nanosec", nsec)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"time_from_start.{name} {v!r} is not a number")
        if not 0 <= nsec < NANOSECONDS:
            raise ValueError(f"time_from_start.nanosec {nsec!r} is not in [0, 1e9)")
        return float(sec) + float(nsec) / NANOSECONDS
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"time_from_start {value!r} is neither {{sec, nanosec}} nor seconds")
    return float(value)


def traj_document(
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray | None,
    *,
    release: dict[str, Any] | None,
    target: np.ndarray | None,
    timing: str,
    robot_config: dict[str, Any],
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The TRAJ.json object of a sampled joint trajectory (see the module docstring):
    ``times`` [M] s, ``positions`` / ``velocities`` / ``accelerations`` [M, 6] (accelerations
    None: zeros), ``release`` the trigger dict (``ReleaseTrigger.to_json()``) or None; ``extra``
    (``duration``, ``summary``, ``notes``) is added as is."""
    times = np.asarray(times, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64)
    velocities = np.asarray(velocities, dtype=np.float64)
    acc = (
        np.zeros_like(positions)
        if accelerations is None
        else np.asarray(accelerations, dtype=np.float64)
    )
    points = [
        {
            "positions": q.tolist(),
            "velocities": v.tolist(),
            "accelerations": a.tolist(),
            "time_from_start": to_stamp(t),
        }
        for t, q, v, a in zip(times, positions, velocities, acc, strict=True)
    ]
    doc: dict[str, Any] = {
        "format": TRAJ_FORMAT,
        "version": TRAJ_VERSION,
        "joint_names": list(ur5e.JOINT_NAMES),
        "points": points,
        "release": release,
        "target": None if target is None else np.asarray(target, dtype=np.float64).tolist(),
        "timing": timing,
    }
    doc.update(extra or {})
    doc["robot_config"] = robot_config
    return doc


def write_traj_json(path: str | os.PathLike[str], document: dict[str, Any]) -> None:
    """Write a TRAJ.json object (from :func:`traj_document`) atomically, after checking that it
    reads back (:func:`read_traj_json`)."""
    read_traj_json(document, source=str(path))
    write_json_atomic(path, document)


@dataclass
class TrajRelease:
    """The ``release`` object of a TRAJ.json."""

    positions: np.ndarray | None  # [6] trigger joint state; None: the gripper never opens
    tolerance: float  # rad, every joint
    time: float | None  # s, when the planned trajectory fires the trigger
    open_time: float | None  # s, when the gripper is open (``time`` + compensated delay)
    tool_position: np.ndarray | None  # [3] planned TCP position at release
    tool_velocity: np.ndarray | None  # [3] planned TCP velocity at release


@dataclass
class TrajFile:
    """A TRAJ.json read and checked by :func:`read_traj_json`: the one type of the file, for
    the simulator (``mimic.robot_sim.load_trajectory`` adds the limit checks), the rerun view
    and the tests."""

    source: str
    times: np.ndarray  # [N] s from start
    positions: np.ndarray  # [N, 6] rad
    velocities: np.ndarray  # [N, 6] rad/s
    accelerations: np.ndarray | None  # [N, 6] rad/s^2, None when a point has none
    release: TrajRelease
    target: np.ndarray | None  # [3] robot base frame
    timing: str | None
    robot_config: dict[str, Any]
    raw: dict[str, Any]
    tool: np.ndarray  # [4, 4] flange -> TCP (``robot_config.tool``; identity when absent)
    arm: str = "ur5e"  # ``robot_config.robot.arm`` (mimic.robot.arms)

    @property
    def duration(self) -> float:
        """The last point's time (s)."""
        return float(self.times[-1])

    def spline(self) -> CubicHermiteSpline:
        """Cubic Hermite interpolation of the positions with the given velocities, as a
        joint-streaming controller interpolates (C1; accelerations are its derivative)."""
        return CubicHermiteSpline(self.times, self.positions, self.velocities, axis=0)


def read_traj_json(
    traj: dict[str, Any] | str | os.PathLike[str], source: str | None = None
) -> TrajFile:
    """Read and check a TRAJ.json (a path or the already-loaded dict) against the contract of the
    module docstring; :class:`TrajFileError` names the file and the reason otherwise."""
    if isinstance(traj, dict):
        data, source = traj, source or "<trajectory>"
    else:
        path = Path(traj)
        source = source or str(path)
        if not path.is_file():
            raise TrajFileError(f"{path}: {_not_traj(path, 'no such trajectory file')}")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise TrajFileError(
                f"{path}: {size / 2**20:.1f} MiB is more than a joint trajectory's bound of "
                f"{MAX_FILE_BYTES / 2**20:g} MiB ({MAX_POINTS} points); not read"
            )
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise TrajFileError(f"{path}: {_not_traj(path, f'not valid JSON ({exc})')}") from None
    try:
        return _parse(data, source)
    except (KeyError, TypeError, ValueError) as exc:
        reason = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
        why = f"not a usable mimic joint trajectory ({reason})"
        if not isinstance(traj, dict):
            why = _not_traj(Path(traj), why)
        raise TrajFileError(f"{source}: {why}") from None


def _not_traj(path: Path, reason: str) -> str:
    """``reason``, or what the file is instead when it is another of mimic's files (a plan CSV
    given to ``mimic sim-throw``), and which command takes it."""
    from mimic.sniff import what_is

    other = what_is(path, expected="traj")
    if other is None:
        return reason
    return f"not a joint trajectory: {other}"


def tool_from_config(robot_config: dict[str, Any] | None) -> np.ndarray:
    """Flange -> TCP transform from a TRAJ.json ``robot_config`` (identity when absent).

    The layout ``mimic plan`` writes is ``RobotConfig.model_dump()``: ``tool = {offset, rpy_deg}``,
    read with :class:`mimic.robot.config.ToolConfig`. Also accepted: ``tool_offset`` / ``tool`` as
    ``[x, y, z]``, UR's TCP convention ``[x, y, z, rx, ry, rz]`` (rotation vector) or a 4x4 matrix.
    """
    out = np.eye(4)
    if not robot_config:
        return out
    value = None
    for key in ("tool", "tool_offset"):
        if robot_config.get(key) is not None:
            value = robot_config[key]
            break
    if value is None:
        return out
    if isinstance(value, dict):
        try:
            return ToolConfig.model_validate(value).matrix()
        except Exception as exc:  # pydantic ValidationError: report as a bad field
            raise ValueError(f"robot_config.tool is invalid ({exc})") from None
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == (4, 4):
        return arr
    if arr.shape == (3,):
        out[:3, 3] = arr
        return out
    if arr.shape == (6,):
        out[:3, 3] = arr[:3]
        out[:3, :3] = Rotation.from_rotvec(arr[3:]).as_matrix()
        return out
    raise ValueError(f"tool offset must have 3 or 6 numbers or be 4x4, got shape {arr.shape}")


def _vector(value: Any, n: int, what: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,) or not np.isfinite(arr).all():
        raise ValueError(f"{what} must be {n} finite numbers")
    return arr


def _parse(data: Any, source: str) -> TrajFile:
    if not isinstance(data, dict) or data.get("format") != TRAJ_FORMAT:
        raise ValueError(f"'format' is not {TRAJ_FORMAT!r}")
    names = list(data["joint_names"])
    if names != list(ur5e.JOINT_NAMES):
        raise ValueError(f"joint_names {names} are not the UR5e's {list(ur5e.JOINT_NAMES)}")
    points = data["points"]
    if not isinstance(points, list) or len(points) < 2:
        raise ValueError("needs at least two points")
    if len(points) > MAX_POINTS:
        raise ValueError(f"{len(points)} points is more than the bound of {MAX_POINTS} points")
    for i, p in enumerate(points):
        if len(p["positions"]) != 6 or len(p.get("velocities") or [0.0] * 6) != 6:
            raise ValueError(f"point {i}: needs 6 positions and 6 velocities")
    times = np.array([from_stamp(p["time_from_start"]) for p in points])
    pos = np.array([p["positions"] for p in points], dtype=np.float64)
    vel = np.array([p.get("velocities") or [0.0] * 6 for p in points], dtype=np.float64)
    if pos.shape != (len(points), 6) or vel.shape != (len(points), 6):
        raise ValueError("every point needs 6 positions (and 6 velocities)")
    if not (np.isfinite(pos).all() and np.isfinite(vel).all() and np.isfinite(times).all()):
        raise ValueError("points contain NaN or infinite values")
    if abs(times[0]) > 1e-9 or np.any(np.diff(times) <= 0):
        raise ValueError("time_from_start must start at 0 and increase strictly")
    version = data.get("version", TRAJ_VERSION)
    if version != TRAJ_VERSION:
        raise ValueError(f"version {version!r} is not supported (this mimic reads {TRAJ_VERSION})")
    if times[-1] > MAX_DURATION_S or np.diff(times).max() > MAX_POINT_GAP_S:
        k = int(np.argmax(np.diff(times)))
        raise ValueError(
            f"time_from_start jumps by {np.diff(times)[k]:.6g} s after point {k} and ends at "
            f"{times[-1]:.6g} s: a throw lasts at most {MAX_DURATION_S:g} s with points at most "
            f"{MAX_POINT_GAP_S:g} s apart"
        )
    acc = None
    if all(p.get("accelerations") is not None for p in points):
        acc = np.array([p["accelerations"] for p in points], dtype=np.float64)
        if acc.shape != pos.shape or not np.isfinite(acc).all():
            acc = None
    rel = data.get("release") or {}
    tolerance = float(rel.get("tolerance", TRIGGER_TOLERANCE_RAD))
    if not tolerance > 0:
        raise ValueError("release.tolerance must be positive")
    t_fire, t_open = rel.get("time"), rel.get("open_time", rel.get("time"))
    release = TrajRelease(
        positions=_vector(rel.get("positions"), 6, "release.positions"),
        tolerance=tolerance,
        time=None if t_fire is None else float(t_fire),
        open_time=None if t_open is None else float(t_open),
        tool_position=_vector(rel.get("tool_position"), 3, "release.tool_position"),
        tool_velocity=_vector(rel.get("tool_velocity"), 3, "release.tool_velocity"),
    )
    robot_config = data.get("robot_config") or {}
    if not isinstance(robot_config, dict):
        raise ValueError("robot_config must be an object")
    return TrajFile(
        source=source,
        times=times,
        positions=pos,
        velocities=vel,
        accelerations=acc,
        release=release,
        target=_vector(data.get("target"), 3, "target"),
        timing=data.get("timing"),
        robot_config=robot_config,
        raw=data,
        tool=tool_from_config(robot_config),
        arm=str((robot_config.get("robot") or {}).get("arm", "ur5e")),
    )

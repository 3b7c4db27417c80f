"""A recording, a dataset or a TRAJ.json as a rerun recording file (``.rrd``), on one timeline.

Why: rerun's viewer (``rerun FILE.rrd``) scrubs 3-D data over time, which is how a person checks
a session, the demonstrations a policy learnt from, or the planned throw. Everything is on the
timeline :data:`TIMELINE` (seconds):

- a recording: every body at ``/bodies/NAME`` (its samples as points; tracking gaps left out) and
  its whole path as a trail at ``/bodies/NAME/trail``; time from the first sample of the file;
- a dataset: each kept demonstration at ``/demos/ID/effector`` (position relative to the motion
  start, metres) with its trail, its target at ``/demos/ID/target`` and its events (motion start,
  release, end) as text at ``/demos/ID/events``; time = the time signal ``t``;
- a TRAJ.json: the arm (base, the six joint frames and the TCP, from the arm's FK, as one line
  strip per instant) at ``/robot/arm``, the TCP at ``/robot/tool`` with its trail, the release
  event (``/robot/events``) and point, the target at ``/target``, and the bottle's drag flight
  (``a = -g e_z - k|v|v`` from the planned release state, k from the plan) at ``/bottle`` until it
  crosses the target plane; robot base frame, time from the trajectory start.

The file is written in memory and renamed into place (never half-written).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from mimic.errors import InputError, MimicError
from mimic.features import IDX, POS, TARGET, release_index
from mimic.io_utils import atomic_path, check_output_file

TIMELINE = "time"
#: Sampling of the planned arm and the bottle's flight (Hz).
VIEW_RATE_HZ = 100.0
#: What `mimic view` takes, by mimic.sniff's kind.
VIEWABLE = ("recording", "dataset", "traj")


class RerunMissing(MimicError):
    """rerun-sdk is not installed (the optional extra ``rerun``)."""


@dataclass
class ViewSummary:
    """What :func:`write_rrd` wrote: the file, what it showed and the entity paths logged."""

    path: Path
    kind: str
    entities: list[str] = field(default_factory=list)
    duration_s: float = 0.0


def rerun_module() -> ModuleType:
    """``rerun``, or a RerunMissing that says how to install it."""
    try:
        import rerun
    except ImportError:
        raise RerunMissing(
            "rerun-sdk is not installed; install the extra: .venv/bin/python -m pip install -e "
            "'.[rerun]'"
        ) from None
    return rerun


class _Log:
    """One rerun recording stream and the entity paths written to it."""

    def __init__(self, rr: ModuleType) -> None:
        self.rr = rr
        self.stream = rr.new_recording("mimic")
        self.memory = self.stream.memory_recording()
        self.entities: list[str] = []
        self.end = 0.0

    def _path(self, parts: list[str]) -> str:
        """The entity path of ``parts`` (each escaped: a demo id or topic may hold ``/``, ``:``)."""
        name = "/" + "/".join(self.rr.escape_entity_path_part(p) for p in parts)
        if name not in self.entities:
            self.entities.append(name)
        return name

    def points(self, parts: list[str], times: np.ndarray, xyz: np.ndarray) -> None:
        """One point per instant (rows of ``xyz`` at ``times``, seconds)."""
        if not len(times):
            return
        self.rr.send_columns(
            self._path(parts),
            indexes=[self.rr.TimeSecondsColumn(TIMELINE, np.asarray(times, dtype=np.float64))],
            columns=self.rr.Points3D.columns(positions=np.asarray(xyz, dtype=np.float32)),
            recording=self.stream,
            strict=True,
        )
        self.end = max(self.end, float(np.max(times)))

    def static(self, parts: list[str], archetype: Any) -> None:
        """A timeless entity (a trail, a target)."""
        self.rr.log(self._path(parts), archetype, static=True, recording=self.stream, strict=True)

    def at(self, parts: list[str], time: float, archetype: Any) -> None:
        """One archetype at one instant."""
        self.stream.set_time_seconds(TIMELINE, float(time))
        self.rr.log(self._path(parts), archetype, recording=self.stream, strict=True)
        self.end = max(self.end, float(time))

    def trail(self, parts: list[str], xyz: np.ndarray) -> None:
        if len(xyz) >= 2:
            self.static(parts, self.rr.LineStrips3D([np.asarray(xyz, dtype=np.float32)]))

    def data(self) -> bytes:
        self.stream.flush(blocking=True)
        return bytes(self.memory.drain_as_bytes())


def body_parts(name: str) -> list[str]:
    """Entity path parts of a body: a bag topic's own levels (``/mocap_node/Bottle/Odom`` ->
    ``mocap_node, Bottle, Odom``), else the name as one part."""
    return [p for p in name.split("/") if p] or [name]


def _log_recording(log: _Log, source: Path) -> None:
    from mimic.recording import read_recording

    rec = read_recording(source)
    starts = [float(b.times[0]) for b in rec.bodies.values() if len(b)]
    t0 = min(starts) if starts else 0.0
    for name, body in rec.bodies.items():
        ok = body.valid
        parts = ["bodies", *body_parts(name)]
        log.points(parts, body.times[ok] - t0, body.positions[ok])
        log.trail([*parts, "trail"], body.positions[ok])


def _log_dataset(log: _Log, source: Path) -> None:
    from mimic.dataset import load_dataset

    ds = load_dataset(source)
    rr = log.rr
    for demo in ds.kept("all"):
        seq = ds.sequence(demo.id)
        t, xyz = seq[:, IDX["t"]], seq[:, POS]
        log.points(["demos", demo.id, "effector"], t, xyz)
        log.trail(["demos", demo.id, "trail"], xyz)
        log.static(["demos", demo.id, "target"], rr.Points3D([seq[0, TARGET]], radii=0.05))
        events = [(0, "motion start")]
        r = release_index(seq[:, IDX["g"]])
        if r is not None:
            events.append((r, "release"))
        events.append((len(seq) - 1, "end"))
        for step, text in events:
            log.at(["demos", demo.id, "events"], t[step], rr.TextLog(text))


def _tool(robot_config: dict[str, Any]) -> np.ndarray:
    """Flange -> TCP of the plan (identity when the plan names none)."""
    from mimic.robot.config import ToolConfig

    tool = robot_config.get("tool")
    return ToolConfig.model_validate(tool).matrix() if isinstance(tool, dict) else np.eye(4)


def arm_chain(positions: np.ndarray, robot_config: dict[str, Any]) -> np.ndarray:
    """[N, 8, 3]: base, the six joint frames' origins and the TCP, for joint states [N, 6]."""
    from mimic.robot import ur5e
    from mimic.robot.arms import get_arm

    arm = get_arm(str((robot_config.get("robot") or {}).get("arm", "ur5e")))
    frames = ur5e.link_frames(positions, arm.dh)
    tcp = ur5e.fk(positions, _tool(robot_config), arm.dh)
    return np.concatenate([frames[:, :, :3, 3], tcp[:, None, :3, 3]], axis=1)


def bottle_flight(
    position: np.ndarray, velocity: np.ndarray, k: float, plane_z: float
) -> tuple[np.ndarray, np.ndarray]:
    """Times (s from release) and positions [n, 3] of the drag flight down to ``z = plane_z``."""
    from mimic.flight import fly_to_plane, integrate
    from mimic.physics import GRAVITY

    state = np.concatenate([position, velocity])[None]
    _, when = fly_to_plane(state, k, plane_z)
    duration = float(when[0]) if np.isfinite(when[0]) else 2.0
    n = max(2, math.ceil(duration * VIEW_RATE_HZ))
    path = integrate(state, np.array([k]), GRAVITY, duration / n, n)[0, :, :3]
    return np.linspace(0.0, duration, n + 1), path


def _log_traj(log: _Log, source: Path) -> None:
    from scipy.interpolate import CubicHermiteSpline

    from mimic.robot.release_physics import DEFAULT_DRAG_K
    from mimic.robot.traj_json import read_traj_json

    f = read_traj_json(source)
    rr = log.rr
    n = max(2, math.ceil(float(f.times[-1]) * VIEW_RATE_HZ) + 1)
    times = np.linspace(0.0, float(f.times[-1]), n)
    q = CubicHermiteSpline(f.times, f.positions, f.velocities, axis=0)(times)
    chain = arm_chain(q, f.robot_config)
    for t, links in zip(times, chain, strict=True):
        log.at(["robot", "arm"], t, rr.LineStrips3D([links.astype(np.float32)]))
    log.points(["robot", "tool"], times, chain[:, -1])
    log.trail(["robot", "tool", "trail"], chain[:, -1])
    if f.target is not None:
        log.static(["target"], rr.Points3D([f.target], radii=0.05))
    rel = f.release
    t_rel = rel.open_time if rel.open_time is not None else rel.time
    if t_rel is None or rel.tool_position is None or rel.tool_velocity is None:
        return
    log.at(["robot", "events"], t_rel, rr.TextLog("release (gripper open)"))
    log.static(["robot", "release"], rr.Points3D([rel.tool_position], radii=0.03))
    k = (f.raw.get("summary") or {}).get("drag_k")
    k = float(k) if isinstance(k, (int, float)) else DEFAULT_DRAG_K
    plane = float(f.target[2]) if f.target is not None else 0.0
    ft, path = bottle_flight(rel.tool_position, rel.tool_velocity, k, plane)
    log.points(["bottle"], t_rel + ft, path)
    log.trail(["bottle", "trail"], path)


_LOGGERS = {"recording": _log_recording, "dataset": _log_dataset, "traj": _log_traj}


def _kind(source: Path) -> str:
    from mimic.sniff import KINDS, kind_of, missing

    gone = missing(source, "recording, dataset or TRAJ.json")
    if gone is not None:
        raise InputError(f"{source}: {gone}")
    kind = kind_of(source)
    if kind not in VIEWABLE:
        what = f"this is {KINDS[kind][0]}" if kind in KINDS else "not a file mimic knows"
        raise InputError(
            f"{source}: {what}; `mimic view` shows a recording, a dataset folder or a TRAJ.json"
        )
    return str(kind)


def write_rrd(source: str | os.PathLike[str], out: str | os.PathLike[str]) -> ViewSummary:
    """Log ``source`` (a recording file, a dataset folder or a TRAJ.json, told apart by
    :mod:`mimic.sniff`) to the rerun file ``out`` (see the module doc for what goes where)."""
    source, out = Path(source), Path(out)
    if out.suffix != ".rrd":
        raise InputError(f"{out}: a rerun recording file ends in .rrd")
    check_output_file(out)
    kind = _kind(source)
    log = _Log(rerun_module())
    _LOGGERS[kind](log, source)
    with atomic_path(out) as tmp:
        Path(tmp).write_bytes(log.data())
    return ViewSummary(out, kind, log.entities, log.end)

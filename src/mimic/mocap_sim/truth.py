"""The truth file (``<recording>.truth.json``) as typed records, checked by mypy where the
simulator builds it, where ``write_session`` completes and writes it and where ``mimic simulate``
presents it. The lowest module of the package with ``plane``: it imports nothing of it.

Each demonstration's row (``demos``) stays a plain dict: its keys are listed in
docs/simulator.md and read by ``shared/tools/compare_truth.py``."""

from __future__ import annotations

from typing import Any, TypedDict


class NetTruth(TypedDict):
    """The net: its kind, slope (deg), plane normal and downhill direction (world frame; None
    for a flat net) and the catch delay range (s) when configured."""

    kind: str
    slope_deg: float
    normal: list[float]
    downhill: list[float] | None
    catch_delay_s: list[float] | None


class DeliveryTruth(TypedDict):
    """How the samples reached the recorder: forward-fill grid (Hz), bursts, pre-cut windows."""

    forward_fill_hz: float | None
    burst_interval_s: list[float] | None
    bursts_per_s: float | None
    window_s: float | None
    window_lead_s: list[float] | None


class _RecordingKeys(TypedDict):
    path: str  # the recording's file name, beside the truth file
    format: str


class RecordingTruth(_RecordingKeys, total=False):
    """The recording the truth describes: its file, format and what its stamps are; a bag's
    message type, a Motive CSV's axes."""

    stamps: str
    msgtype: str
    y_up: bool


class WorldTruth(TypedDict):
    """The throw frame in the world: yaw (deg) and offset (m)."""

    yaw_deg: float
    offset: list[float]


class _TruthKeys(TypedDict):
    """The session's settings, known before any sample is simulated."""

    format: str  # "mimic-truth"
    version: int
    seed: int
    style: str
    n_demos: int
    topics: dict[str, str]  # role (effector, object, net) -> topic or Motive body name
    datum_xy: list[float]
    datum_tolerance_xy: list[float]
    target_plane_z: float
    throw_axis: str  # "-x", "+x", "+y" or "-y" (world frame)
    net_position: list[float]
    net_length: float
    net_half_width: float
    camera_rate_hz: float
    grip_offset: list[float]
    bottle: dict[str, float]
    demos: list[dict[str, Any]]


class TruthFile(_TruthKeys, total=False):
    """The truth file: the session's settings, the variations it drew, the span of its samples,
    the delivery, the recording, and one row per demonstration (``demos``)."""

    tumble: dict[str, Any] | None
    start_time: float
    duration_s: float
    net: NetTruth
    drag_k: float | list[float] | None
    stamp_clock: str
    clock_drift_ppm: float
    camera_rate_true_hz: float
    marker_offsets: dict[str, list[float]]
    world: WorldTruth
    delivery: DeliveryTruth
    recording: RecordingTruth

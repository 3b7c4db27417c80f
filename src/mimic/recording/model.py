"""The in-memory form of a motion-capture recording: one BodyTrack per tracked rigid body."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class BodyTrack:
    """Poses of one rigid body over time, on the recording's own clock.

    ``times`` are float64 seconds (header stamps for bags, the Time column for Motive CSV, frame
    times for C3D); ``positions`` are N×3 metres in the recording's world frame (z up after any
    axis conversion); ``orientations`` are N×4 unit quaternions (x, y, z, w). A sample where
    tracking was lost holds NaN in its position and orientation rows (never dropped or shifted).
    """

    name: str
    times: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    source: str = ""  # file the track came from
    format: str = ""  # "ros1", "ros2-sqlite3", "ros2-mcap", "motive-csv", "c3d"
    topic: str = ""  # bag topic, Motive rigid-body name, or C3D marker set
    msgtype: str = ""  # ROS message type, or "motive/RigidBody", "c3d/markers"

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.orientations = np.asarray(self.orientations, dtype=np.float64).reshape(-1, 4)
        n = len(self.times)
        if len(self.positions) != n or len(self.orientations) != n:
            raise ValueError(
                f"body {self.name!r}: {n} times, {len(self.positions)} positions, "
                f"{len(self.orientations)} orientations"
            )

    def __len__(self) -> int:
        return len(self.times)

    @property
    def valid(self) -> np.ndarray:
        """Boolean mask of samples whose pose is finite (tracked)."""
        return np.isfinite(self.positions).all(axis=1) & np.isfinite(self.orientations).all(axis=1)

    @property
    def duration(self) -> float:
        """Seconds from first to last sample (0 for fewer than two samples)."""
        return float(self.times[-1] - self.times[0]) if len(self) > 1 else 0.0


@dataclass
class Recording:
    """All rigid bodies read from one file, keyed by body name (bag topic or Motive body name)."""

    path: str
    format: str
    bodies: dict[str, BodyTrack] = field(default_factory=dict)

    def __getitem__(self, name: str) -> BodyTrack:
        return self.body(name)

    def body(self, name: str) -> BodyTrack:
        """The track called ``name``; a clear RecordingError listing the bodies there otherwise."""
        from mimic.errors import RecordingError

        if name not in self.bodies:
            have = ", ".join(sorted(self.bodies)) or "none"
            raise RecordingError(self.path, f"no body or topic {name!r} (available: {have})")
        return self.bodies[name]

    def names(self) -> list[str]:
        """Body names in insertion order."""
        return list(self.bodies)

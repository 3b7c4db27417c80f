"""Settings of ``mimic simulate``: one pydantic model a TOML file fills (``--config sim.toml``);
the command's options are generated from its fields (:mod:`mimic.cli_options`), so a new setting
is one field here, and :func:`mimic.mocap_sim.simulate_session` takes the model.

Precedence, lowest first: the model's defaults, the named ``family``'s settings
(:func:`mimic.mocap_sim.families.resolve_family`), the keys the TOML file sets, the options given
on the command line. Simple bounds (``ge``/``le``) are the fields' own, so the TOML file and the
command line check them alike; the ranges that depend on other settings are checked by
:func:`mimic.mocap_sim.simulate_session`. A field's ``json_schema_extra`` may name its option
(``{"cli": ["--demos", "-n"]}``, default ``--field-name``) and how it is written
(``"metavar": "LO:HI"``).
"""

from __future__ import annotations

import math
import os
from typing import Any, ClassVar

import numpy as np
from pydantic import ConfigDict, Field, ValidationError

from mimic.config import StrictModel, describe_errors, load_toml_model
from mimic.errors import ConfigError
from mimic.mocap_sim.plane import DEFAULT_SLOPE_DEG, NetPlane

Pair = tuple[float, float]

#: published throw axis -> yaw (deg) of the world transform from the throw frame (throws along -x)
THROW_AXES = {"-x": 0.0, "+x": 180.0, "+y": -90.0, "-y": 90.0}


class SessionGeometry(StrictModel):
    """Where things are: the lab geometry of a simulated session.

    ``datum_xy``, ``net_position`` etc. are in the *throw frame*, where throws go along -x (as in
    the reference lab). The published world is that frame rotated about the datum by the yaw that
    turns -x into ``throw_axis`` ("-x", "+x", "+y", "-y") and shifted so the datum lies at
    ``world_datum_xy`` (default: where it is): ``p_world = Rz(yaw) (p - datum) + world_datum``.
    Everything published and the truth are in the world frame. Coordinates (``_xy``, ``_z``,
    positions) are metres.
    """

    model_config = ConfigDict(frozen=True)
    renamed_keys: ClassVar[dict[str, str]] = {
        "net_length": "net_length_m",
        "net_half_width": "net_half_width_m",
    }

    datum_xy: Pair = Field(
        (0.94, 0.32),
        description="Datum (the tool's holder) x, y in the throw frame (m).",
        json_schema_extra={"metavar": "X,Y"},
    )
    datum_tolerance_xy: Pair = Field(
        (0.05, 0.05),
        description="Half-widths of the datum box written to the truth file (m).",
        json_schema_extra={"metavar": "DX,DY"},
    )
    datum_z: float = Field(1.0, description="Height of the tool resting in its holder (m).")
    plane_z: float = Field(0.0, description="Height of the target plane, the floor (m).")
    net_position: tuple[float, float, float] = Field(
        (-0.06, 0.32, 0.4),
        description="Net front edge x, y and surface height z in the throw frame (m).",
        json_schema_extra={"metavar": "X,Y,Z"},
    )
    net_length_m: float = Field(
        4.0, description="Net length from its front edge, along -x when flat (m)."
    )
    net_half_width_m: float = Field(1.5, description="Net half-width across the throw, in y (m).")
    net_slope_deg: float | None = Field(
        None,
        description="Net slope (deg): > 0 rises away from the thrower, < 0 a chute; None: the net "
        "kind's default (0 flat, 35 slide, 0 drop).",
        json_schema_extra={"cli": "--net-slope"},
    )
    catch_delay_s: Pair | None = Field(
        None,
        description="Keep only throws whose bottle touches the net lo-hi seconds after release "
        "(s; None: any).",
        json_schema_extra={"cli": "--catch-delay", "metavar": "LO:HI"},
    )
    throw_axis: str = Field("-x", description="World axis of the throws: -x, +x, +y or -y.")
    world_datum_xy: Pair | None = Field(
        None,
        description="Datum x, y in the published world (m; None: datum_xy).",
        json_schema_extra={"cli": "--datum", "metavar": "X,Y"},
    )

    def world_transform(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(yaw rad, rotation matrix M, offset o) with p_world = M p + o."""
        if self.throw_axis not in THROW_AXES:
            raise ConfigError(
                f"unknown throw_axis {self.throw_axis!r} (choose from {', '.join(THROW_AXES)})"
            )
        yaw = math.radians(THROW_AXES[self.throw_axis])
        c, s = round(math.cos(yaw)), round(math.sin(yaw))  # multiples of 90 deg: exact
        m = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=np.float64)
        datum = np.array([*self.datum_xy, 0.0])
        world = np.array([*(self.world_datum_xy or self.datum_xy), 0.0])
        return yaw, m, world - m @ datum

    def net_plane(self, kind: str = "flat") -> NetPlane:
        """The net's plane in the throw frame for net ``kind``."""
        slope = self.net_slope_deg if self.net_slope_deg is not None else DEFAULT_SLOPE_DEG[kind]
        x, y, z = self.net_position
        return NetPlane(x, y, z, math.radians(slope), self.net_length_m, self.net_half_width_m)


class SimConfig(StrictModel):
    """All the settings of ``mimic simulate`` (a TOML file: top-level keys plus ``[geometry]``)."""

    family: str | None = Field(
        None,
        description="Named session family (default, arrival, short-slide, rotated, fast, paper, "
        "tumbling); the other keys override its settings.",
    )
    demos: int = Field(
        10,
        ge=1,
        description="Number of demonstrations.",
        json_schema_extra={"cli": ["--demos", "-n"]},
    )
    seed: int = Field(0, description="Seed of every random draw (same seed, same file).")
    style: str = Field(
        "compact",
        description="compact: yaw within +-30 deg, targets 1.5-1.8 m; wide: +-90 deg, 1.6-3.6 m; "
        "paper: compact, targets -0.22..+0.02 m sideways (towards -y), releases up to 0.45 m "
        "ahead, backswings 0.3-0.55 s.",
    )
    format: str | None = Field(
        None,
        description="ros1, ros2 (sqlite3), ros2-mcap, motive-csv or c3d (None: from the output's "
        "suffix; a folder: ros2 or the family's ROS 2 storage; else the family's, else ros1).",
    )
    msgtype: str = Field(
        "nav_msgs/msg/Odometry",
        description="Bag message type: nav_msgs/msg/Odometry, geometry_msgs/msg/PoseStamped or "
        "geometry_msgs/msg/TransformStamped.",
    )
    aborted_fraction: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="Fraction of throws swung, never released.",
        json_schema_extra={"cli": "--aborted"},
    )
    occluded_fraction: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="Fraction of throws whose flight is not tracked.",
        json_schema_extra={"cli": "--occluded"},
    )
    camera_rate_hz: float = Field(
        120.0,
        description="Mocap camera rate (Hz, 10-1000).",
        json_schema_extra={"cli": "--camera-rate"},
    )
    dropout_rate: float = Field(
        0.002,
        ge=0.0,
        le=1.0,
        description="Probability that a body's frame is lost (0-1).",
        json_schema_extra={"cli": "--dropout"},
    )
    occlusions_per_min: float = Field(
        0.0,
        ge=0.0,
        description="Extra occlusion gaps (0.05-0.4 s) per body per minute.",
        json_schema_extra={"cli": "--occlusions"},
    )
    position_noise_m: float = Field(
        0.0002,
        ge=0.0,
        description="Mocap position noise, standard deviation per axis (m).",
        json_schema_extra={"cli": "--position-noise"},
    )
    orientation_noise_rad: float = Field(
        0.002, description="Mocap orientation noise, standard deviation (rad)."
    )
    drag_k: float | Pair | None = Field(
        None,
        description="Drag k (1/m, a = -g e_z - k|v|v) of every throw, or [lo, hi] drawn per "
        "throw (see drag_k_distribution); within 0.05-1.0 (None: the bottle's 0.168).",
        json_schema_extra={"metavar": "K|LO:HI"},
    )
    drag_k_distribution: str = Field(
        "uniform",
        description="How a per-throw k is drawn from drag_k = [lo, hi]: uniform, or lognormal "
        "with lo and hi its quartiles (redrawn within 0.05-1.0).",
    )
    net: str = Field(
        "flat",
        description="Catch net: flat (settles at once), slide (inclined, slides down) or drop "
        "(gives way, falls 8-30 cm).",
    )
    stamp_clock: str = Field(
        "exposure",
        description="Header stamps: exposure (camera time) or arrival (the recorder's arrival "
        "time: latency, stalls, bursts 20 us apart).",
    )
    clock_drift_ppm: float = Field(0.0, description="Camera clock runs this many ppm fast.")
    marker_offset_m: float = Field(
        0.0,
        description="Distance of the tracked pivots of bottle and tool from the bottle centre / "
        "nominal tool point (m, random directions).",
        json_schema_extra={"cli": "--marker-offset"},
    )
    grip_distance_m: float | None = Field(
        None,
        description="Distance of the gripped bottle's centre from the tool's nominal point (m; "
        "None: 0.065).",
    )
    forward_fill_hz: float | None = Field(
        None,
        description="Resample the delivered stream onto this grid by forward fill (Hz; bags "
        "only; stamps on the grid, repeats bit-identical; None: publish every frame).",
        json_schema_extra={"cli": "--forward-fill"},
    )
    burst_interval_s: Pair | None = Field(
        None,
        description="With forward_fill_hz: the driver delivers frames in bursts [lo, hi] s apart "
        "(triangular, mode hi); None: every frame at its arrival.",
        json_schema_extra={"metavar": "LO:HI"},
    )
    window_s: float | None = Field(
        None,
        description="Keep only a window of this many seconds per demonstration (pre-cut "
        "windows, no samples between them; None: the whole session).",
        json_schema_extra={"cli": "--window"},
    )
    window_lead_s: Pair = Field(
        (0.0, 0.4),
        description="A window starts this many seconds (drawn from [lo, hi]) before the motion.",
        json_schema_extra={"metavar": "LO:HI"},
    )
    tumbling: bool = Field(
        False,
        description="Tumbling bottle: spin about a random axis, attitude-dependent drag, tracked "
        "pivot off the centre of mass.",
    )
    tumble_spin_rev_s: Pair = Field(
        (1.0, 3.0),
        description="Tumbling: spin rate range (rev/s).",
        json_schema_extra={"metavar": "LO:HI"},
    )
    tumble_drag_variation: Pair = Field(
        (0.3, 0.5),
        description="Tumbling: eps range of k(theta) = k (1 - eps cos 2 theta), theta between the "
        "long axis and the velocity.",
        json_schema_extra={"metavar": "LO:HI"},
    )
    tumble_com_offset_m: Pair = Field(
        (0.02, 0.04),
        description="Tumbling: distance range of the tracked pivot from the centre of mass (m).",
        json_schema_extra={"metavar": "LO:HI"},
    )
    y_up: bool = Field(False, description="motive-csv: write Motive's default Y-up axes.")
    geometry: SessionGeometry = Field(
        SessionGeometry(), description="Datum, target plane, net placement and world frame."
    )


def load_sim_config(path: str | os.PathLike[str] | None) -> SimConfig:
    """Read a ``mimic simulate`` TOML file (None: the defaults); ConfigError names file and key."""
    return load_toml_model(path, SimConfig)


def sim_config(**values: Any) -> SimConfig:
    """A :class:`SimConfig` from keyword values (the Python API's keywords): a wrong name, type
    or bound is a ConfigError naming the key and the value, as in a TOML file."""
    try:
        return SimConfig.model_validate(values)
    except ValidationError as exc:
        raise ConfigError(describe_errors(exc, SimConfig)) from None

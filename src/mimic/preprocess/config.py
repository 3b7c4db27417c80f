"""Session configuration of the pre-processing stage (paper Section 5.2), loaded from TOML.

Every key is optional; the defaults fit what ``mimic simulate`` writes; every key's meaning and
unit is its field's description (the config reference in the docs is generated from them).
Unknown keys are an error, and a key renamed since an earlier release names its new name.
"""

from __future__ import annotations

import os
from typing import ClassVar, Literal

from pydantic import Field, field_validator

from mimic.config import StrictModel, load_toml_model
from mimic.features import RATE_HZ
from mimic.physics import GRAVITY

Pair = tuple[float, float]


class BodiesConfig(StrictModel):
    """Which recorded bodies play which role: bag topics, or rigid-body names of a Motive CSV.

    A name that is not in a file is also looked up by its segments (``/mocap_node/Bottle/Odom``
    finds the Motive rigid body ``Bottle``), so one config serves a bag and its CSV export.
    """

    effector: str = Field(
        "/mocap_node/TrashPickup/Odom", description="Topic or rigid body of the tool (effector)."
    )
    object: str = Field(
        "/mocap_node/Bottle/Odom", description="Topic or rigid body of the thrown object."
    )
    net: str = Field("/mocap_node/CatchNet/Odom", description="Topic or rigid body of the net.")
    z_up: bool = Field(
        False,
        description="Convert a Y-up Motive export (Motive's default axes) to z up; bags are z up.",
    )
    markers: dict[str, list[str]] = Field(
        default_factory=dict,
        description="Rigid bodies fitted to named markers, for C3D and Qualisys 3D recordings "
        "whose markers have no 'Subject:' prefix: body name -> its marker labels (three or "
        'more), e.g. Tool = ["T1", "T2", "T3"]; `mimic preprocess --bodies '
        "NAME=MARKER,MARKER,...` sets it. These bodies then take the roles above (by name, path "
        "segment, else from the motion).",
    )

    @field_validator("markers")
    @classmethod
    def _three_markers(cls, value: dict[str, list[str]]) -> dict[str, list[str]]:
        for name, labels in value.items():
            if not name.strip():
                raise ValueError("a marker set needs a body name")
            if len({m.strip() for m in labels if m.strip()}) < 3:
                raise ValueError(f"body {name!r}: a rigid body needs three or more markers")
        return value


class ResampleConfig(StrictModel):
    """Eq. 8: every body onto one common time grid."""

    rate_hz: float = Field(
        RATE_HZ,
        ge=10.0,
        le=1000.0,
        description="Grid rate (Hz): the dataset's step rate, carried into training, rollouts "
        "and plans.",
    )
    method: Literal["linear", "ffill"] = Field(
        "linear",
        description="linear: position + SLERP between the bracketing samples; ffill: the paper's "
        "forward fill.",
    )
    max_gap_s: float = Field(
        0.1, gt=0, description="Tracking gaps longer than this are never bridged (NaN) (s)."
    )
    clock: Literal["auto", "capture", "stamps"] = Field(
        "auto",
        description="Stamp clock: auto (capture times of a fitted camera lattice where one "
        "fits), capture (always snap) or stamps (as recorded).",
    )


class SplitConfig(StrictModel):
    """Eq. 9: a demonstration starts after the effector has rested in the datum box."""

    renamed_keys: ClassVar[dict[str, str]] = {"tolerance_xy": "tolerance_xy_m"}

    datum_xy: Pair | Literal["auto"] = Field(
        "auto",
        description='Where the tool rests before each demonstration (m, world), or "auto": the '
        "spot it dwells at most often with a throw after it.",
    )
    tolerance_xy_m: Pair = Field(
        (0.05, 0.05), description="Half-widths of the datum box in x and y (m)."
    )
    mode: Literal["auto", "datum", "windows"] = Field(
        "auto",
        description="How demonstrations are split: datum (a rest at the datum before each), "
        "windows (the recording is already cut: each tracked stretch, or file, is one) or auto "
        "(datum where a rest spot with throws is found or datum_xy is set, else windows if every "
        "tracked stretch is short).",
    )
    window_gap_s: float = Field(
        0.5,
        gt=0,
        description="windows: an untracked gap of the effector this long separates two "
        "windows (s).",
    )
    window_min_s: float = Field(
        0.5, gt=0, description="windows: a tracked stretch shorter than this is no window (s)."
    )
    window_max_s: float = Field(
        10.0,
        gt=0,
        description="auto: the recording is taken as cut windows only when no stretch is longer "
        "than this (s).",
    )
    dwell_s: float = Field(
        1.0, gt=0, description="Rest in the datum box that starts a demonstration (s)."
    )
    dwell_speed_mps: float = Field(
        0.05,
        gt=0,
        description="Auto datum: speeds up to this (or rest_speed_mps, if larger) count as "
        "resting (m/s).",
    )
    dwell_still_m: float = Field(
        0.03, gt=0, description="Auto datum: a rest stays within a box this wide (m)."
    )
    dwell_radius_m: float = Field(
        0.15, gt=0, description="Auto datum: rests closer than this are one spot (m)."
    )
    dwell_throw_speed_mps: float = Field(
        1.5,
        gt=0,
        description="Auto datum: a rest is followed by a throw when the speed exceeds this "
        "(m/s) ...",
    )
    dwell_follow_s: float = Field(
        3.0, gt=0, description="Auto datum: ... within this long after the rest (s)."
    )

    @field_validator("datum_xy", mode="before")
    @classmethod
    def _datum(cls, v: object) -> object:
        if isinstance(v, str) and v != "auto":
            raise ValueError('datum_xy must be [x, y] or "auto"')
        return v

    @field_validator("tolerance_xy_m")
    @classmethod
    def _positive(cls, v: Pair) -> Pair:
        if min(v) <= 0:
            raise ValueError("tolerance half-widths must be positive")
        return v


class EventsConfig(StrictModel):
    """Eq. 10-15: smoothing, derivatives and the thresholds of the events, in physical units."""

    renamed_keys: ClassVar[dict[str, str]] = {
        "motion_speed": "motion_speed_mps",
        "rest_speed": "rest_speed_mps",
        "release_accel": "release_accel_mps2",
        "release_distance": "release_distance_m",
        "freefall_accel_tol": "freefall_accel_tol_mps2",
    }

    throw_axis: Literal["auto", "x", "-x", "y", "-y"] = Field(
        "auto",
        description="World axis the object is thrown along (Eq. 15); auto: the one closest to "
        "the datum-to-net direction.",
    )
    smooth_s: float = Field(
        0.05, ge=0, description="Width of the centred rolling mean before differentiating (s)."
    )
    derivative_s: float = Field(
        0.03, gt=0, description="Half-width of the windowed derivative estimator of Eq. 11 (s)."
    )
    motion_speed_mps: float = Field(
        0.25,
        gt=0,
        description="Eq. 12: motion starts when the effector speed first exceeds this (m/s) ...",
    )
    rest_speed_mps: float = Field(
        0.02, gt=0, description="... traced back to where the speed was last below this (m/s)."
    )
    rest_noise_factor: float = Field(
        2.0,
        gt=0,
        description="The rest level is at least this times the median speed measured during the "
        "rest (mocap noise; ratio).",
    )
    release_accel_mps2: float = Field(
        8.0,
        gt=0,
        description="Eq. 13: release when the effector-object distance's second derivative "
        "exceeds this (m/s^2) ...",
    )
    release_distance_m: float = Field(
        0.03,
        gt=0,
        description="... once the distance has grown by at least this over its held value (m) ...",
    )
    release_sustain_s: float = Field(0.03, gt=0, description="... for at least this long (s).")
    hold_window_s: float = Field(
        0.5,
        gt=0,
        description="The held distance (and the held object offset) is measured over this long "
        "before motion start (s).",
    )
    refine_release: Literal["flight", "hinge", "none"] = Field(
        "flight",
        description="Release refinement: flight (held object meets its fitted flight), hinge "
        "(onset of the distance growth) or none (Eq. 13).",
    )
    refine_lead_s: float = Field(
        0.25,
        gt=0,
        description="Refinement: release candidates start this long before the growth is seen (s).",
    )
    hinge_margin_s: float = Field(
        0.15, gt=0, description="hinge: the fit window starts this long before the candidates (s)."
    )
    refine_after_s: float = Field(
        0.05,
        ge=0,
        description="Refinement: the fit window ends this long after the growth is seen (s).",
    )
    hinge_step_s: float = Field(
        0.0005, gt=0, description="hinge: spacing of the candidate onset times (s)."
    )
    flight_refine_half_s: float = Field(
        0.04,
        gt=0,
        description="flight: half-width of the quadratic fit around the velocity match (s; at "
        "least 4 samples).",
    )
    release_velocity_scale_mps: float = Field(
        0.07,
        gt=0,
        description="flight: a velocity mismatch of this size (m/s) weighs as much as a position "
        "gap between the held object and the flight as large as the gap's own uncertainty (the "
        "object's residuals against the held model just before the release and against the "
        "flight just after it): position counts where both models fit the object closely, the "
        "velocity match where they do not.",
    )
    release_fit_noise_m: float = Field(
        0.0007,
        gt=0,
        description="flight: where the object's samples scatter about the fitted flight from "
        "sample to sample by more than this (m) just after the release (stamps no camera "
        "lattice explains), the quadratic around the velocity match widens in proportion, up "
        "to 10 samples a side.",
    )
    occluded_min_s: float = Field(
        0.1,
        gt=0,
        description="No release seen and the object untracked for longer than this: "
        "flight_occluded (s).",
    )
    leave_window_s: float = Field(
        0.2,
        gt=0,
        description="The object must be tracked over this long before the Eq. 13 release (s) ...",
    )
    leave_untracked_max: float = Field(
        0.3,
        ge=0,
        le=1,
        description="... untracked in at most this share of it, else flight_occluded (0-1).",
    )
    freefall_accel_tol_mps2: float = Field(
        5.0,
        gt=0,
        description="Eq. 14: free fall while the acceleration stays within this of gravity plus "
        "drag along -v (m/s^2).",
    )
    freefall_noise_factor: float = Field(
        3.0,
        gt=0,
        description="The free-fall tolerance is at least this times the acceleration noise at "
        "rest (ratio).",
    )
    freefall_skip_s: float = Field(
        0.03,
        ge=0,
        description="Samples this long after release are skipped (the hand still touches it) (s).",
    )
    freefall_lookback_s: float = Field(
        0.15,
        ge=0,
        description="The free-fall search starts this long before the Eq. 13 release (s).",
    )
    min_freefall_s: float = Field(
        0.1, gt=0, description="A free-fall segment shorter than this is no segment (s)."
    )
    net_reach_m: float = Field(
        0.1,
        ge=0,
        le=1.0,
        description="An object that travels toward the net and stops within this of the net "
        "body's coordinate along the throw axis has passed it: a net catches the tracked point "
        "a few cm short of its own origin (m).",
    )
    after_net_s: float = Field(
        0.5,
        ge=0,
        description="The free-fall search ends this long after the object passes the net (s).",
    )
    release_gap_m: float = Field(
        0.03,
        gt=0,
        description="Flag a release whose fitted flight, traced back, is this far from the held "
        "object (m) ...",
    )
    release_disagree_s: float = Field(
        0.15,
        gt=0,
        description="... or whose refined time is this far from the Eq. 13 estimate (s).",
    )
    gravity: float = Field(GRAVITY, gt=0, description="Gravitational acceleration (m/s^2).")
    max_throw_s: float = Field(
        3.0, gt=0, description="The release must come within this long after motion start (s)."
    )


class TargetConfig(StrictModel):
    """Fig. 4: the target is where the fitted flight crosses the plane z = plane_z."""

    renamed_keys: ClassVar[dict[str, str]] = {
        "drag_coefficient": "drag_k",
        "terminal_speed_range": "terminal_speed_range_mps",
        "max_fit_rms": "max_fit_rms_m",
    }

    plane_z: float = Field(0.0, description="Height of the target plane (m, world).")
    method: Literal["drag", "parabola"] = Field(
        "drag",
        description="drag: fit the quadratic-drag flight and integrate it to the plane; "
        "parabola: the paper's linear + quadratic fit.",
    )
    drag_k: float | None = Field(
        None,
        ge=0,
        description="Drag k (1/m) of a = -g e_z - k|v|v for every throw; None: estimated per "
        "throw, shrunk toward the recording's.",
    )
    terminal_speed_range_mps: Pair = Field(
        (4.0, 30.0),
        description="Physical range of the terminal speed sqrt(g / k) (m/s): bounds every k fit.",
    )
    max_fit_rms_m: float = Field(
        0.01,
        gt=0,
        description="A flight fit leaving a larger RMS residual is rejected, bad_flight_fit (m), "
        "unless the recording's own noise explains more (fit_noise_factor) ...",
    )
    pivot: Literal["auto", "off"] = Field(
        "auto",
        description="auto: where the object turns in flight (pivot_min_rotation_deg), the "
        "tracked point is taken as centre of mass + R(t) o, o (body frame) fitted per throw and "
        "pooled over the session where it is consistent; the target is where the centre of mass "
        "crosses the plane; off: the tracked point flies.",
    )
    pivot_min_rotation_deg: float = Field(
        30.0,
        gt=0,
        description="The object's orientation must change by at least this over the flight for "
        "its pivot offset to be fitted (deg).",
    )
    fit_noise_factor: float = Field(
        3.0,
        gt=0,
        description="... the gate is at least this times the rms a true flight leaves on this "
        "recording: sqrt(position noise^2 + (speed x timing noise)^2) (ratio).",
    )
    position_noise_m: float = Field(
        0.001,
        gt=0,
        description="Position noise of a tracked body (m rms): the floor of the noise model.",
    )
    max_extrapolation_s: float = Field(
        3.0,
        gt=0,
        description="Longest extrapolation from the end of the free-fall segment to the plane (s).",
    )


class SessionConfig(StrictModel):
    """All the settings of ``mimic preprocess``; stored as ``config`` in dataset.json."""

    bodies: BodiesConfig = Field(BodiesConfig(), description="Which bodies play which role.")
    resample: ResampleConfig = Field(ResampleConfig(), description="The common time grid.")
    split: SplitConfig = Field(SplitConfig(), description="Where demonstrations start.")
    events: EventsConfig = Field(EventsConfig(), description="Motion, release and flight.")
    target: TargetConfig = Field(TargetConfig(), description="The landing point on the plane.")


def load_session_config(path: str | os.PathLike[str] | None) -> SessionConfig:
    """Read a session TOML file (None: the defaults); ConfigError names the file and key."""
    return load_toml_model(path, SessionConfig)

"""A whole simulated throwing session: demonstrator, bottle, net, mocap transport, truth file.

Each demonstration: the tool rests in its holder at the datum (1-3 s), the demonstrator swings
(backswing, forward swing), opens the gripper at the release point with the velocity solved for
the sampled target (drag flight), follows through, walks to the net to pick the bottle up and
brings tool and bottle back to the datum. Aborted demonstrations swing without releasing; in
flight-occluded ones the bottle is not tracked from release until the net catches it.
Every random draw comes from ``numpy.random.Generator(seed)`` (the motion, the transport) and a
second generator seeded by ``[seed, 1]`` (the session variations: per-throw drag, net slide /
drop parameters, marker offset directions): the same seed gives the same bits, and the default
session draws exactly what it did before the variations existed.

Session variations (keywords of :func:`simulate_session`, see its docstring and the README):
per-throw drag ``drag_k``; the net kind ``net`` ("flat", "slide", "drop", :mod:`.net`) with its
placement, slope and catch delay in :class:`SessionGeometry`; ``stamp_clock`` ("exposure" or
"arrival") and ``clock_drift_ppm``; camera rates 10-1000 Hz (60-360 tested); ``marker_offset_m``;
the published world (``SessionGeometry.throw_axis``, ``world_datum_xy``: a yaw by a multiple of
90 deg about the datum plus a shift). The simulation runs in the throw frame (throws along -x)
and everything published, and the truth, is mapped to the world frame at the end. The paper's
recording regime (bursts forward-filled onto a grid, pre-cut windows: :mod:`.delivery`) and a
tumbling bottle (:mod:`.tumble`) draw from generators of their own (``[seed, 3]``, ``[seed, 2]``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, overload

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.errors import ConfigError, MimicError
from mimic.mocap_sim.bottle import (
    Flight,
    simulate_flight,
    solve_release_velocity,
    tumble,
)
from mimic.mocap_sim.config import SessionGeometry, SimConfig
from mimic.mocap_sim.delivery import (
    burst_arrivals,
    burst_times,
    forward_fill,
    window_grid,
    window_mask,
)
from mimic.mocap_sim.families import family_topics, resolve_family
from mimic.mocap_sim.human import (
    STYLES,
    Quintic,
    ThrowStyle,
    ToolPath,
    append_swing,
    euler_to_rotation,
    plan_swing,
    walk_duration,
)
from mimic.mocap_sim.net import NET_KINDS, Catch, SlideCatch, catch_bottle
from mimic.mocap_sim.transport import (
    TransportConfig,
    frame_times,
    lost_frames,
    noisy_poses,
    record_times,
    serialize_arrivals,
)
from mimic.mocap_sim.truth import TruthFile
from mimic.mocap_sim.tumble import (
    Tumble,
    TumbleRanges,
    draw_com_offset,
    draw_tumble,
    mean_drag_k,
    simulate_tumbling_flight,
    solve_tumbling_release,
)
from mimic.physics import Bottle
from mimic.quaternions import continuous_hemisphere
from mimic.recording.model import BodyTrack

TOPICS = {
    "effector": "/mocap_node/TrashPickup/Odom",
    "object": "/mocap_node/Bottle/Odom",
    "net": "/mocap_node/CatchNet/Odom",
}
MOTIVE_NAMES = {"effector": "TrashPickup", "object": "Bottle", "net": "CatchNet"}
FORMATS = ("ros1", "ros2", "ros2-mcap", "motive-csv", "c3d")
STAMP_CLOCKS = ("exposure", "arrival")
ODOMETRY = "nav_msgs/msg/Odometry"
DRAG_K_RANGE = (0.05, 1.0)  # 1/m, allowed per-throw drag constants
#: how a per-throw k is drawn from ``drag_k = (lo, hi)``: uniformly on [lo, hi], or lognormal
#: with lo and hi its quartiles (redrawn until within DRAG_K_RANGE)
DRAG_K_DISTRIBUTIONS = ("uniform", "lognormal")

# Bottle centre in the tool frame while gripped (small offset, so the bottle in the holder also
# lies inside the datum box), and the bottle's orientation relative to the tool.
GRIP_OFFSET = np.array([0.025, 0.0, -0.06])
GRIP_ROTATION = Rotation.from_euler("x", 90, degrees=True)
LYING = Rotation.from_euler("y", 90, degrees=True)  # bottle axis horizontal on the net


@dataclass
class SimulatedSession:
    """Simulator output after the mocap transport.

    ``tracks`` (key = topic) hold only the delivered samples (lost frames are not published);
    ``record_times`` the recorder's arrival time of each of those samples; ``frame_times`` the
    camera exposure grid and ``frame_index[topic]`` each delivered sample's frame number, from
    which :meth:`frame_grid_tracks` rebuilds a Motive-style export (NaN where lost).
    ``true_tracks`` are the noise-free published poses (pivots, world frame) at the true frame
    times (for tests and figures). ``frame_times`` are on the true clock (that of the truth);
    ``frame_stamps`` are the same frames on the camera's clock (k / rate from the first frame:
    differs only with a clock drift), the Time of a Motive / C3D export. With a forward fill
    (``forward_fill_hz``) ``frame_times`` is the grid (only its points inside the windows, if
    any) and ``frame_index`` indexes it.
    """

    tracks: dict[str, BodyTrack]
    record_times: dict[str, np.ndarray]
    truth: TruthFile
    frame_times: np.ndarray
    frame_index: dict[str, np.ndarray]
    true_tracks: dict[str, BodyTrack] = field(default_factory=dict)
    frame_stamps: np.ndarray | None = None

    def frame_grid_tracks(self, names: Mapping[str, str] | None = None) -> list[BodyTrack]:
        """Tracks on the shared camera frame grid (exact frame times), NaN rows where lost;
        ``names`` maps topic -> body name (default: Motive rigid-body names)."""
        if names is None:
            rev = {v: k for k, v in self.truth["topics"].items()}
            names = {t: MOTIVE_NAMES.get(rev.get(t, ""), t) for t in self.tracks}
        out = []
        n = len(self.frame_times)
        grid = self.frame_times if self.frame_stamps is None else self.frame_stamps
        for topic, tr in self.tracks.items():
            pos = np.full((n, 3), np.nan)
            quat = np.full((n, 4), np.nan)
            idx = self.frame_index[topic]
            pos[idx] = tr.positions
            quat[idx] = tr.orientations
            name = names[topic]
            out.append(
                BodyTrack(
                    name=name,
                    times=grid.copy(),
                    positions=pos,
                    orientations=quat,
                    topic=name,
                    msgtype="motive/RigidBody",
                )
            )
        return out


@dataclass
class _Demo:
    """Internal record of one simulated demonstration."""

    index: int
    kind: str
    rest_start: float
    motion_start: float
    start_position: np.ndarray
    start_yaw: float
    drag_k: float | None = None
    throw: _Throw | None = None  # None for an aborted demonstration
    release_or_swing: float = 0.0  # release (or, aborted, the would-be release) time
    window: tuple[float, float] | None = None  # pre-cut window [start, end) of the recording

    @property
    def release_time(self) -> float | None:
        return None if self.throw is None else self.throw.release_time

    @property
    def grasp_time(self) -> float | None:
        return None if self.throw is None else self.throw.grasp_time


@dataclass
class _Throw:
    """What only a demonstration that released the bottle has: its flight, catch and pick-up."""

    release_time: float
    flight: Flight
    catch: Catch
    release_effector: tuple[np.ndarray, np.ndarray, np.ndarray]  # effector p, v, omega (world)
    omega: np.ndarray  # bottle spin, rad/s
    rest_rotation: Rotation  # of the bottle lying in the net
    grasp_time: float
    lift_time: float
    tumble: Tumble | None = None  # a tumbling bottle (attitude-dependent drag)


def _rest_state(
    rng: np.random.Generator,
    style: ThrowStyle,
    geo: SessionGeometry,
    grip: np.ndarray = GRIP_OFFSET,
) -> np.ndarray:
    """Grip state of the tool resting in its holder: datum +- 1 cm, yaw within the style."""
    yaw = float(rng.uniform(-style.yaw, style.yaw))
    eff = np.array(
        [
            geo.datum_xy[0] + rng.uniform(-0.01, 0.01),
            geo.datum_xy[1] + rng.uniform(-0.01, 0.01),
            geo.datum_z + rng.uniform(-0.01, 0.01),
        ]
    )
    point = eff + Rotation.from_euler("z", yaw).apply(grip)
    return np.concatenate([point, [yaw, 0.0, 0.0]])


def _effector_pose(
    path: ToolPath, t: np.ndarray, grip: np.ndarray = GRIP_OFFSET
) -> tuple[np.ndarray, Rotation]:
    """Effector (tracked tool body) positions and orientations from the grip-point path."""
    state = path.evaluate(np.atleast_1d(t))
    rot = euler_to_rotation(state[:, 3:])
    return state[:, :3] - rot.apply(grip), rot


def _effector_velocity(
    path: ToolPath, t: float, h: float = 1e-5, grip: np.ndarray = GRIP_OFFSET
) -> tuple[np.ndarray, np.ndarray]:
    """Linear and angular (world) velocity of the effector at ``t`` (central differences)."""
    p, r = _effector_pose(path, np.array([t - h, t + h]), grip)
    v = (p[1] - p[0]) / (2 * h)
    omega = (r[1] * r[0].inv()).as_rotvec() / (2 * h)
    return v, omega


def _sample_throw(
    rng: np.random.Generator,
    style: ThrowStyle,
    geo: SessionGeometry,
    start: np.ndarray,
    bottle: Bottle,
    *,
    net_kind: str = "flat",
    xrng: np.random.Generator | None = None,
    drag_k: float | tuple[float, float] | None = None,
    k_dist: str = "uniform",
    tumble: Tumble | None = None,
) -> tuple[np.ndarray, np.ndarray, Flight, Catch, float]:
    """Target first, then a human release point and elevation, then the release velocity whose
    drag flight (this throw's k) crosses the target plane at the target; resample until the flight
    passes the net's front edge, lands on the net (within ``geo.catch_delay_s`` of release) and
    the speed is human-like (2.5-6.5 m/s). Returns (release point, velocity, flight, catch, k).

    The per-throw k and the net's slide / drop parameters come from ``xrng`` (a second stream),
    so the default session (one k, flat net) draws exactly what it always did from ``rng``; when
    no throw reaches a target, a new target (and k) is drawn: far targets with a high k are
    slightly rarer than uniform draws would make them. ``k_dist``: how k is drawn from a range
    (:data:`DRAG_K_DISTRIBUTIONS`). With a ``tumble`` (:mod:`.tumble`) a candidate that passes
    with the constant k is solved again (and checked again) with the attitude-dependent drag.
    """
    net = geo.net_plane(net_kind)
    window = geo.catch_delay_s
    xrng = xrng if xrng is not None else np.random.default_rng(0)

    def accept(flight: Flight) -> Catch | None:
        catch = catch_bottle(net_kind, flight, net, bottle.diameter / 2, xrng)
        if catch is None or catch.caught_time >= flight.crossing_time:
            return None
        if window is not None and not window[0] <= catch.caught_time <= window[1]:
            return None
        return catch

    for attempt in range(12):
        d = float(rng.uniform(*style.distance))
        lateral = style.lateral_bias + float(rng.uniform(-style.lateral, style.lateral))
        target = np.array([start[0] - d, start[1] + lateral, geo.plane_z])
        model = bottle
        if drag_k is not None:
            k = _draw_k(xrng, drag_k, k_dist)
            model = replace(bottle, drag_k_per_m=k)
        # the reference session keeps its 200 tries; with a k range, a far target and a high k may
        # be out of reach of a human throw: redraw both sooner
        tries = 200 if attempt == 0 and not isinstance(drag_k, tuple) else 40
        found = _release_to(rng, style, geo, start, target, lateral, model, tries, accept, tumble)
        if found is not None:
            return (*found, model.drag_k)
    raise MimicError(f"no human-like throw reaches target {target.round(3).tolist()}")


def _release_to(
    rng: np.random.Generator,
    style: ThrowStyle,
    geo: SessionGeometry,
    start: np.ndarray,
    target: np.ndarray,
    lateral: float,
    model: Bottle,
    tries: int,
    accept: Callable[[Flight], Catch | None],
    tumble: Tumble | None,
) -> tuple[np.ndarray, np.ndarray, Flight, Catch] | None:
    """Up to ``tries`` human release points and elevations for ``target``: the first whose
    solved release is human-like (2.5-6.5 m/s) and whose flight ``accept`` takes (point,
    velocity, flight, catch), or None."""
    for _ in range(tries):
        p_rel = np.array(
            [
                start[0] - rng.uniform(0.05, style.release_ahead),
                start[1] + lateral * rng.uniform(0.0, 0.15) + rng.uniform(-0.05, 0.05),
                rng.uniform(1.05, 1.5),
            ]
        )
        elevation = float(rng.uniform(*style.elevation))
        v = solve_release_velocity(p_rel, target, elevation, model, geo.plane_z)
        speed = float(np.linalg.norm(v))
        if not 2.5 <= speed <= 6.5:
            continue
        flight = simulate_flight(p_rel, v, model, geo.plane_z)
        catch = accept(flight)
        if catch is not None and tumble is not None:
            v = solve_tumbling_release(
                p_rel, target, elevation, model.drag_k, tumble, geo.plane_z, speed
            )
            if not 2.5 <= float(np.linalg.norm(v)) <= 6.5:
                continue
            flight = simulate_tumbling_flight(p_rel, v, model.drag_k, tumble, geo.plane_z)
            catch = accept(flight)
        if catch is None:
            continue
        return p_rel, v, flight, catch
    return None


def _draw_k(rng: np.random.Generator, drag_k: float | tuple[float, float], dist: str) -> float:
    """One throw's k: ``drag_k`` itself, or drawn from the range by ``dist``."""
    if not isinstance(drag_k, tuple):
        return float(drag_k)
    if dist == "uniform":
        return float(rng.uniform(*drag_k))
    # lognormal with quartiles lo, hi: median sqrt(lo hi), sigma = ln(hi / lo) / (2 z_0.75)
    lo, hi = drag_k
    mu, sigma = 0.5 * math.log(lo * hi), math.log(hi / lo) / (2 * 0.6744897501960817)
    for _ in range(1000):
        k = float(math.exp(rng.normal(mu, sigma)))
        if DRAG_K_RANGE[0] <= k <= DRAG_K_RANGE[1]:
            return k
    raise ConfigError(f"drag_k quartiles {drag_k} put no draw within {DRAG_K_RANGE}")


def _check_options(
    drag_k: float | tuple[float, float] | None,
    net: str,
    stamp_clock: str,
    clock_drift_ppm: float,
    marker_offset_m: float,
    geo: SessionGeometry,
) -> float | tuple[float, float] | None:
    """Validate the session-variation options (ConfigError); return ``drag_k`` normalized."""
    lo, hi = DRAG_K_RANGE
    ks: tuple[float, ...]
    if drag_k is not None:
        if isinstance(drag_k, (tuple, list)):
            if len(drag_k) != 2:
                raise ConfigError(f"drag_k must be a float or a (lo, hi) pair, got {drag_k!r}")
            drag_k = (float(drag_k[0]), float(drag_k[1]))
            ks = drag_k
            if drag_k[0] > drag_k[1]:
                raise ConfigError(f"drag_k range {drag_k} must have lo <= hi")
        else:
            drag_k = float(drag_k)
            ks = (drag_k,)
        if not all(lo <= k <= hi for k in ks):
            raise ConfigError(f"drag_k must lie in [{lo}, {hi}] 1/m, got {drag_k}")
    if net not in NET_KINDS:
        raise ConfigError(f"unknown net {net!r} (choose from {', '.join(NET_KINDS)})")
    slope = geo.net_slope_deg
    if net == "slide" and slope is not None and not 5.0 <= abs(slope) <= 80.0:
        raise ConfigError(f"a slide net needs a slope of 5-80 deg (either sign), got {slope}")
    if slope is not None and not abs(slope) <= 80.0:
        raise ConfigError(f"net_slope_deg must lie in [-80, 80], got {slope}")
    if stamp_clock not in STAMP_CLOCKS:
        raise ConfigError(
            f"unknown stamp_clock {stamp_clock!r} (choose from {', '.join(STAMP_CLOCKS)})"
        )
    if not abs(clock_drift_ppm) <= 1000.0:
        raise ConfigError(f"clock_drift_ppm must lie in [-1000, 1000], got {clock_drift_ppm}")
    if not 0.0 <= marker_offset_m <= 0.1:
        raise ConfigError(f"marker_offset_m must lie in [0, 0.1] m, got {marker_offset_m}")
    geo.world_transform()  # ConfigError on an unknown throw axis
    if geo.catch_delay_s is not None and not 0 < geo.catch_delay_s[0] < geo.catch_delay_s[1]:
        raise ConfigError(f"catch_delay_s must be (lo, hi) with 0 < lo < hi: {geo.catch_delay_s}")
    return drag_k


#: Most demonstrations one simulated session holds (~1 day of recording, ~10 GB of samples
#: would be 100x that): bounded before any array is sized by it.
MAX_DEMOS = 10_000

#: The recording's clock at its start (s) unless a caller gives another (frame-grid formats: 0).
DEFAULT_EPOCH = 1_700_000_000.0


@dataclass(frozen=True)
class _Streams:
    """The session's random streams, one per concern, so that a variation that draws leaves the
    others' draws as they were: the motion and the transport (``seed``), the session variations
    (``[seed, 1]``: per-throw k, net parameters, marker offsets), the tumble (``[seed, 2]``) and
    the delivery regime (``[seed, 3]``: bursts, windows)."""

    motion: np.random.Generator
    variation: np.random.Generator
    tumble: np.random.Generator
    delivery: np.random.Generator

    @classmethod
    def of(cls, seed: int) -> _Streams:
        return cls(
            np.random.default_rng(seed),
            np.random.default_rng([seed, 1]),
            np.random.default_rng([seed, 2]),
            np.random.default_rng([seed, 3]),
        )


@dataclass(frozen=True)
class _Setup:
    """The checked settings of one session, in the forms the steps use."""

    cfg: SimConfig  # family resolved
    style: ThrowStyle
    geo: SessionGeometry
    grip: np.ndarray  # bottle centre in the tool frame
    bottle: Bottle
    drag_k: float | tuple[float, float] | None  # normalized
    ranges: TumbleRanges
    transport: TransportConfig
    topics: dict[str, str]  # body key -> topic
    epoch: float


def simulate_session(
    config: SimConfig,
    *,
    topics: Mapping[str, str] | None = None,
    epoch: float = DEFAULT_EPOCH,
    bottle: Bottle | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimulatedSession:
    """Simulate the session ``config`` describes (its family resolved, :func:`resolve_family`):
    ``config.demos`` demonstrations of ``config.style`` with ``config.seed``.

    Returns the mocap output after transport plus the truth dict (schema of the truth file). The
    settings are :class:`SimConfig`'s fields (see their descriptions, or docs/config.md); the
    defaults give the reference session. Besides the config: ``topics`` (topic per body key
    "effector", "object", "net"; default the family's, else :data:`TOPICS`), ``epoch`` (the
    clock at the recording's start), ``bottle`` (default :class:`mimic.physics.Bottle`: k 0.168)
    and ``progress(done, total)``, called after each demonstration.

    The session's motion draws come from ``seed``'s generator in the same order whatever the
    stamp clock, so two sessions differing only in ``stamp_clock`` share their motion exactly.
    """
    setup = _setup(resolve_family(config), topics, epoch, bottle)
    streams = _Streams.of(setup.cfg.seed)
    cfg = setup.cfg
    com_offset = draw_com_offset(streams.tumble, setup.ranges) if cfg.tumbling else None
    path, demos = _simulate_demos(setup, streams, progress)
    path.hold(0.6)  # back at the datum, shorter than a dwell: no further demonstration
    t_end = path.end_time + 0.2
    path.hold(0.2)
    # camera frames on the true clock; a drifting camera clock runs rate * (1 + drift) fast
    true_rate = cfg.camera_rate_hz * (1.0 + cfg.clock_drift_ppm * 1e-6)
    frames = frame_times(epoch, t_end, true_rate)
    offsets = _marker_offsets(streams.variation, cfg.marker_offset_m)
    if com_offset is not None:  # the tracked pivot = com + R (marker offset + com offset)
        offsets["object"] = offsets["object"] + com_offset
    true = _true_poses(path, demos, frames, setup.geo, cfg.net, offsets, setup.grip)
    if cfg.window_s is not None:
        _cut_windows(
            streams.delivery, demos, cfg.window_s, cfg.window_lead_s, epoch, cfg.forward_fill_hz
        )
    truth = _session_truth(setup, demos, frames, com_offset, true_rate, offsets)
    yaw, m, o = setup.geo.world_transform()
    if yaw != 0.0 or o.any():
        true = {key: _to_world(pos, quat, yaw, m, o) for key, (pos, quat) in true.items()}
        _truth_to_world(truth, yaw, m, o)
    return _deliver(setup, streams, demos, frames, true, truth)


def _setup(
    cfg: SimConfig, topics: Mapping[str, str] | None, epoch: float, bottle: Bottle | None
) -> _Setup:
    """Check ``cfg`` (ConfigError naming the key) and derive what the steps use."""
    drag_k = _check_config(cfg)
    grip = (
        GRIP_OFFSET
        if cfg.grip_distance_m is None
        else GRIP_OFFSET * (cfg.grip_distance_m / float(np.linalg.norm(GRIP_OFFSET)))
    )
    transport = TransportConfig(
        camera_rate_hz=cfg.camera_rate_hz,
        dropout_rate=cfg.dropout_rate,
        occlusions_per_min=cfg.occlusions_per_min,
        position_noise_m=cfg.position_noise_m,
        orientation_noise_rad=cfg.orientation_noise_rad,
    )
    ranges = TumbleRanges(cfg.tumble_spin_rev_s, cfg.tumble_drag_variation, cfg.tumble_com_offset_m)
    chosen = topics if topics is not None else family_topics(cfg.family)
    return _Setup(
        cfg,
        STYLES[cfg.style],
        cfg.geometry,
        grip,
        bottle or Bottle(),
        drag_k,
        ranges,
        transport,
        _topic_map(chosen),
        epoch,
    )


def _check_config(cfg: SimConfig) -> float | tuple[float, float] | None:
    """Validate the ranges the model's own bounds do not (ConfigError naming the key); return
    ``drag_k`` normalized."""
    if cfg.style not in STYLES:
        raise ConfigError(f"unknown style {cfg.style!r} (choose from {', '.join(STYLES)})")
    if not 1 <= cfg.demos <= MAX_DEMOS:
        raise ConfigError(
            f"--demos / n_demos must lie in [1, {MAX_DEMOS}], got {cfg.demos} (about 10 s of "
            "recording each)"
        )
    for name in ("aborted_fraction", "occluded_fraction", "dropout_rate"):
        if not 0.0 <= getattr(cfg, name) <= 1.0:
            raise ConfigError(f"{name} must lie in [0, 1], got {getattr(cfg, name)}")
    if cfg.aborted_fraction + cfg.occluded_fraction > 1.0:
        raise ConfigError("aborted_fraction + occluded_fraction must not exceed 1")
    if not 10.0 <= cfg.camera_rate_hz <= 1000.0:
        raise ConfigError(f"camera_rate_hz must lie in [10, 1000], got {cfg.camera_rate_hz}")
    drag_k = _check_options(
        cfg.drag_k, cfg.net, cfg.stamp_clock, cfg.clock_drift_ppm, cfg.marker_offset_m, cfg.geometry
    )
    _check_regime(
        cfg.grip_distance_m,
        cfg.drag_k_distribution,
        cfg.forward_fill_hz,
        cfg.burst_interval_s,
        cfg.window_s,
        cfg.window_lead_s,
        (cfg.tumble_spin_rev_s, cfg.tumble_drag_variation, cfg.tumble_com_offset_m),
    )
    return drag_k


def _topic_map(topics: Mapping[str, str] | None) -> dict[str, str]:
    """Topic per body key: :data:`TOPICS` with ``topics`` over it (ConfigError on an unknown key
    or two bodies on one topic)."""
    topic_of = dict(TOPICS)
    if topics is not None:
        unknown = set(topics) - set(TOPICS)
        if unknown:
            raise ConfigError(f"unknown body keys in topics: {sorted(unknown)} ({list(TOPICS)})")
        topic_of.update(topics)
        if len(set(topic_of.values())) != len(topic_of):
            raise ConfigError(f"topics must be distinct: {topic_of}")
    return topic_of


def _demo_kinds(rng: np.random.Generator, cfg: SimConfig) -> list[str]:
    """Which demonstrations are aborted / flight-occluded (exact counts, random positions)."""
    n = cfg.demos
    n_ab = int(round(cfg.aborted_fraction * n))
    n_oc = min(int(round(cfg.occluded_fraction * n)), n - n_ab)
    order = rng.permutation(n)
    kinds = np.array(["ok"] * n, dtype=object)
    kinds[order[:n_ab]] = "aborted"
    kinds[order[n_ab : n_ab + n_oc]] = "flight_occluded"
    return [str(k) for k in kinds]


def _simulate_demos(
    setup: _Setup, streams: _Streams, progress: Callable[[int, int], None] | None
) -> tuple[ToolPath, list[_Demo]]:
    """The tool's path through every demonstration, from rest at the datum, and their records."""
    rng = streams.motion
    kinds = _demo_kinds(rng, setup.cfg)
    state = _rest_state(rng, setup.style, setup.geo, setup.grip)
    epoch = setup.epoch
    path = ToolPath([Quintic(epoch - 1.0, epoch, state, state)])  # at rest when recording starts
    demos: list[_Demo] = []
    for i, kind in enumerate(kinds):
        demo, state = _one_demo(setup, streams, path, state, i, kind)
        demos.append(demo)
        if progress is not None:
            progress(i + 1, len(kinds))
    return path, demos


def _release_euler(rng: np.random.Generator, state: np.ndarray) -> np.ndarray:
    """The tool's attitude at release relative to its rest yaw (drawn)."""
    return np.array(
        [state[3] * rng.uniform(0.2, 0.5), rng.uniform(0.15, 0.5), rng.uniform(-0.1, 0.1)]
    )


def _one_demo(
    setup: _Setup,
    streams: _Streams,
    path: ToolPath,
    state: np.ndarray,
    index: int,
    kind: str,
) -> tuple[_Demo, np.ndarray]:
    """Rest, swing and (unless aborted) throw, watch, pick up and bring back: extends ``path``;
    returns the demonstration and the rest state it ends in."""
    rng, cfg, grip = streams.motion, setup.cfg, setup.grip
    rest_start = path.end_time
    path.hold(float(rng.uniform(1.2, 3.0)))
    start_eff, _ = _effector_pose(path, np.array([path.end_time]), grip)
    demo = _Demo(index, kind, rest_start, path.end_time, start_eff[0], float(state[3]))
    tum = rel_euler = None
    if cfg.tumbling:  # the release attitude first: the flight depends on it
        rel_euler = _release_euler(rng, state)
        r0 = Rotation.from_euler("ZYX", rel_euler) * GRIP_ROTATION
        tum = draw_tumble(streams.tumble, r0, setup.ranges)
    p_rel, v_rel, flight, catch, demo.drag_k = _sample_throw(
        rng,
        setup.style,
        setup.geo,
        start_eff[0],
        setup.bottle,
        net_kind=cfg.net,
        xrng=streams.variation,
        drag_k=setup.drag_k,
        k_dist=cfg.drag_k_distribution,
        tumble=tum,
    )
    if rel_euler is None:
        rel_euler = _release_euler(rng, state)
    plan = plan_swing(rng, state, p_rel, v_rel, rel_euler, backswing_s=setup.style.backswing_s)
    _, t_rel, _ = append_swing(path, plan)
    demo.release_or_swing = t_rel
    next_state = _rest_state(rng, setup.style, setup.geo, grip)
    if demo.kind == "aborted":
        path.hold(float(rng.uniform(0.3, 0.8)))
        dist = float(np.linalg.norm(next_state[:3] - path.end_state()[:3]))
        path.move(walk_duration(rng, dist), next_state)
    else:
        flight.t0 = t_rel
        catch.net_passed_time += t_rel
        catch.caught_time += t_rel
        demo.throw, lifted = _pick_up(rng, path, plan.release, flight, catch, tum, grip)
        dist = float(np.linalg.norm(next_state[:3] - lifted[:3]))
        path.move(walk_duration(rng, dist), next_state, bob=float(rng.uniform(0.01, 0.025)))
    return demo, next_state


def _pick_up(
    rng: np.random.Generator,
    path: ToolPath,
    release: np.ndarray,
    flight: Flight,
    catch: Catch,
    tum: Tumble | None,
    grip: np.ndarray,
) -> tuple[_Throw, np.ndarray]:
    """After a release at ``flight.t0``: the bottle's spin, then the demonstrator watches, walks
    to the bottle (not before it has settled), picks it up and lifts it (extends ``path``).
    Returns the throw's record and the lifted grip state."""
    t_rel = flight.t0
    release_effector = (
        _effector_pose(path, np.array([t_rel]), grip)[0][0],
        *_effector_velocity(path, t_rel, grip=grip),
    )
    if tum is not None:
        omega = tum.omega
    else:
        # bottle spin: the hand's angular velocity plus a tumble about an axis across it
        r_rel = euler_to_rotation(release[3:]) * GRIP_ROTATION
        axis_b = np.array([math.cos(a := rng.uniform(0, 2 * math.pi)), math.sin(a), 0.0])
        spin = r_rel.apply(axis_b)[0] * rng.uniform(4.0, 12.0)
        omega = release_effector[2] + spin
    rest_rotation = Rotation.from_euler("z", rng.uniform(-math.pi, math.pi)) * LYING
    rest_b = catch.rest_position
    above = np.concatenate(
        [rest_b + [0.0, 0.0, 0.08], [rng.uniform(-0.3, 0.3), rng.uniform(0.2, 0.5), 0.0]]
    )
    dist = float(np.linalg.norm(above[:3] - path.end_state()[:3]))
    walk = walk_duration(rng, dist)
    watch = float(rng.uniform(0.2, 0.6))
    settled = catch.caught_time + catch.settle_time + 0.3
    path.hold(max(watch, settled - (path.end_time + walk)))
    path.move(walk, above, bob=float(rng.uniform(0.01, 0.025)))
    path.move(float(rng.uniform(0.3, 0.5)), np.concatenate([rest_b, above[3:]]))
    path.hold(float(rng.uniform(0.3, 0.6)))
    grasp_time = path.end_time
    lifted = np.concatenate([rest_b + [0.0, 0.0, 0.15], above[3:]])
    path.move(float(rng.uniform(0.35, 0.5)), lifted)
    throw = _Throw(
        t_rel, flight, catch, release_effector, omega, rest_rotation, grasp_time, path.end_time, tum
    )
    return throw, lifted


def _session_truth(
    setup: _Setup,
    demos: list[_Demo],
    frames: np.ndarray,
    com_offset: np.ndarray | None,
    true_rate: float,
    offsets: Mapping[str, np.ndarray],
) -> TruthFile:
    """The truth file's dict in the throw frame (the delivery's keys come later)."""
    cfg = setup.cfg
    truth = _truth(
        cfg.seed, cfg.style, cfg.demos, setup.geo, setup.bottle, cfg.camera_rate_hz, demos
    )
    truth["grip_offset"] = _vec(setup.grip)
    truth["tumble"] = (
        None
        if com_offset is None
        else {
            "com_offset": _vec(com_offset),
            "com_offset_m": float(np.linalg.norm(com_offset)),
            "long_axis": [0.0, 0.0, 1.0],
            "spin_rev_s": list(cfg.tumble_spin_rev_s),
            "drag_variation": list(cfg.tumble_drag_variation),
        }
    )
    truth["start_time"] = float(frames[0])
    truth["duration_s"] = float(frames[-1] - frames[0])
    truth["topics"] = dict(setup.topics)
    _variation_truth(
        truth,
        setup.geo,
        cfg.net,
        setup.drag_k,
        cfg.stamp_clock,
        cfg.clock_drift_ppm,
        true_rate,
        offsets,
    )
    return truth


#: what one topic publishes: (stamps, positions, orientations)
_Samples = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass
class _Delivered:
    """The delivered stream of every topic: samples, record times and frame indices."""

    samples: dict[str, _Samples] = field(default_factory=dict)
    record: dict[str, np.ndarray] = field(default_factory=dict)
    index: dict[str, np.ndarray] = field(default_factory=dict)
    true_tracks: dict[str, BodyTrack] = field(default_factory=dict)


def _delivery_grid(
    setup: _Setup, streams: _Streams, demos: list[_Demo], frames: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The forward-fill grid (inside the windows, if any) and the burst times, where the
    config asks for them (None otherwise)."""
    cfg, epoch, rate = setup.cfg, setup.epoch, setup.cfg.forward_fill_hz
    if rate is None:
        return None, None
    windows = [d.window for d in demos if d.window is not None]
    if windows:
        width = float(cfg.window_s or 0)
        grid = np.concatenate([window_grid(epoch, a, width, rate) for a, _ in windows])
    else:
        grid = window_grid(epoch, frames[0], frames[-1] - frames[0], rate)
    bursts = None
    if cfg.burst_interval_s is not None:
        bursts = burst_times(streams.delivery, frames[0], frames[-1] + 0.1, cfg.burst_interval_s)
    return grid, bursts


def _deliver(
    setup: _Setup,
    streams: _Streams,
    demos: list[_Demo],
    frames: np.ndarray,
    true: dict[str, tuple[np.ndarray, np.ndarray]],
    truth: TruthFile,
) -> SimulatedSession:
    """The mocap transport and the recording regime applied to the true poses: what the
    recorder gets, as a :class:`SimulatedSession` (``truth`` completed)."""
    cfg, rng, transport = setup.cfg, streams.motion, setup.transport
    arrival = record_times(rng, frames, transport)
    windows = [d.window for d in demos if d.window is not None]
    grid, bursts = _delivery_grid(setup, streams, demos, frames)
    cam_stamps = (
        frames
        if cfg.clock_drift_ppm == 0
        else setup.epoch + np.arange(len(frames)) / cfg.camera_rate_hz
    )
    out = _Delivered()
    for j, (key, (pos, quat)) in enumerate(true.items()):
        topic = setup.topics[key]
        quat = continuous_hemisphere(quat)
        out.true_tracks[topic] = BodyTrack(topic, frames, pos, quat, topic=topic)
        lost = lost_frames(rng, frames, transport)
        if key == "object":
            for d in demos:
                if d.kind == "flight_occluded" and d.throw is not None:
                    lost |= (frames >= d.throw.release_time) & (frames <= d.throw.catch.caught_time)
        npos, nquat = noisy_poses(rng, pos, quat, transport)
        stamps = cam_stamps + rng.normal(0.0, transport.stamp_jitter_s, len(frames))
        keep = np.nonzero(~lost)[0]
        spacing = j * transport.burst_spacing_s
        if grid is not None:  # forward fill of the (bursty) delivered stream onto the grid
            arr = (
                arrival[keep]
                if bursts is None
                else burst_arrivals(frames[keep], bursts, transport.latency_s)
            )
            src = forward_fill(arr, grid)
            ok = np.nonzero(src >= 0)[0]
            sel = keep[src[ok]]
            out.samples[topic] = (grid[ok], npos[sel], nquat[sel])
            out.record[topic], out.index[topic] = grid[ok] + spacing, ok
            continue
        if windows:
            keep = keep[window_mask(frames[keep], windows)]
        out.samples[topic] = (stamps[keep], npos[keep], nquat[keep])
        out.record[topic], out.index[topic] = arrival[keep] + spacing, keep
    _delivery_truth(truth, cfg, out, bursts, bool(windows) or grid is not None)
    return _session(setup, out, truth, frames, grid, cam_stamps)


def _delivery_truth(
    truth: TruthFile,
    cfg: SimConfig,
    out: _Delivered,
    bursts: np.ndarray | None,
    cut: bool,
) -> None:
    """The truth's ``delivery`` keys, and its span from the samples where windows or a grid
    cut the recording."""
    if cut:
        first = min(float(v[0][0]) for v in out.samples.values() if len(v[0]))
        last = max(float(v[0][-1]) for v in out.samples.values() if len(v[0]))
        truth["start_time"], truth["duration_s"] = first, last - first
    truth["delivery"] = {
        "forward_fill_hz": cfg.forward_fill_hz,
        "burst_interval_s": None if cfg.burst_interval_s is None else list(cfg.burst_interval_s),
        "bursts_per_s": None if bursts is None else float(len(bursts) / (bursts[-1] - bursts[0])),
        "window_s": cfg.window_s,
        "window_lead_s": None if cfg.window_s is None else list(cfg.window_lead_s),
    }


def _session(
    setup: _Setup,
    out: _Delivered,
    truth: TruthFile,
    frames: np.ndarray,
    grid: np.ndarray | None,
    cam_stamps: np.ndarray,
) -> SimulatedSession:
    """The published tracks (arrival stamps serialized like a recorder's) as a session."""
    if grid is None and setup.cfg.stamp_clock == "arrival":
        names = list(out.samples)
        serial = serialize_arrivals(
            [out.record[t] for t in names],
            [out.index[t] for t in names],
            setup.transport.burst_spacing_s,
        )
        for topic, t_arr in zip(names, serial, strict=True):
            out.record[topic] = t_arr
            out.samples[topic] = (t_arr.copy(), *out.samples[topic][1:])
    tracks = {
        t: BodyTrack(t, st, ps, q, topic=t, msgtype=ODOMETRY, format="simulated")
        for t, (st, ps, q) in out.samples.items()
    }
    if grid is not None:
        return SimulatedSession(tracks, out.record, truth, grid, out.index, out.true_tracks)
    stamps = None if cam_stamps is frames else cam_stamps
    return SimulatedSession(tracks, out.record, truth, frames, out.index, out.true_tracks, stamps)


def _check_regime(
    grip_distance_m: float | None,
    drag_k_distribution: str,
    forward_fill_hz: float | None,
    burst_interval_s: tuple[float, float] | None,
    window_s: float | None,
    window_lead_s: tuple[float, float],
    tumble_ranges: tuple[tuple[float, float], ...],
) -> None:
    """Validate the recording-regime and tumble options (ConfigError naming the option)."""
    if grip_distance_m is not None and not 0.02 <= grip_distance_m <= 0.5:
        raise ConfigError(f"grip_distance_m must lie in [0.02, 0.5] m, got {grip_distance_m}")
    if drag_k_distribution not in DRAG_K_DISTRIBUTIONS:
        raise ConfigError(
            f"unknown drag_k_distribution {drag_k_distribution!r} (choose from "
            f"{', '.join(DRAG_K_DISTRIBUTIONS)})"
        )
    if forward_fill_hz is not None and not 10.0 <= forward_fill_hz <= 1000.0:
        raise ConfigError(f"forward_fill_hz must lie in [10, 1000], got {forward_fill_hz}")
    if burst_interval_s is not None:
        if forward_fill_hz is None:
            raise ConfigError("burst_interval_s needs forward_fill_hz (bursts collapse on a grid)")
        lo, hi = burst_interval_s
        if not 0.001 <= lo <= hi <= 0.5:
            raise ConfigError(
                f"burst_interval_s must be (lo, hi) with 0.001 <= lo <= hi <= 0.5, got "
                f"{burst_interval_s}"
            )
    if window_s is not None:
        if not 0.5 <= window_s <= 4.0:
            raise ConfigError(f"window_s must lie in [0.5, 4] s, got {window_s}")
        lo, hi = window_lead_s
        if not 0.0 <= lo <= hi < window_s:
            raise ConfigError(f"window_lead_s must be (lo, hi), 0 <= lo <= hi < window_s: {lo, hi}")
    limits = {"tumble_spin_rev_s": 20.0, "tumble_drag_variation": 0.9, "tumble_com_offset_m": 0.1}
    for (name, top), (lo, hi) in zip(limits.items(), tumble_ranges, strict=True):
        if not 0.0 <= lo <= hi <= top:
            raise ConfigError(f"{name} must be (lo, hi) with 0 <= lo <= hi <= {top}, got {lo, hi}")


def _cut_windows(
    rng: np.random.Generator,
    demos: list[_Demo],
    window_s: float,
    lead_s: tuple[float, float],
    epoch: float,
    grid_hz: float | None,
) -> None:
    """Each demonstration's window: ``window_s`` from ``lead_s`` (drawn) before its motion start,
    the lead shortened where the catch (or an aborted swing's would-be release) would fall less
    than 50 ms before the window's end; snapped to the grid when there is one."""
    for d in demos:
        end = d.throw.catch.caught_time if d.throw is not None else d.release_or_swing
        room = window_s - 0.05 - (end - d.motion_start)
        hi = min(lead_s[1], room)
        lead = float(rng.uniform(lead_s[0], hi)) if hi > lead_s[0] else max(hi, 0.0)
        start = d.motion_start - lead
        if grid_hz is not None:  # the grid point after, or before where that cuts the lead short
            after = float(window_grid(epoch, start, 1.0 / grid_hz, grid_hz)[0])
            start = after if d.motion_start - after >= lead_s[0] else after - 1.0 / grid_hz
        d.window = (start, start + window_s)
    for a, b in zip(demos, demos[1:], strict=False):
        assert a.window is not None and b.window is not None
        if b.window[0] < a.window[1]:
            raise ConfigError(
                f"window_s {window_s} s: the windows of demos {a.index} and {b.index} overlap"
            )


def _marker_offsets(rng: np.random.Generator, d: float) -> dict[str, np.ndarray]:
    """Body-frame vectors of length ``d`` from bottle centre / nominal tool point to the tracked
    pivot (random directions; zero vectors, drawing nothing, when ``d`` is 0)."""
    out = {}
    for key in ("effector", "object"):
        if d > 0:
            u = rng.normal(size=3)
            out[key] = d * u / np.linalg.norm(u)
        else:
            out[key] = np.zeros(3)
    return out


def _to_world(
    pos: np.ndarray, quat: np.ndarray, yaw: float, m: np.ndarray, o: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Poses in the throw frame -> the published world frame (p' = M p + o, R' = Rz(yaw) R)."""
    return pos @ m.T + o, (Rotation.from_euler("z", yaw) * Rotation.from_quat(quat)).as_quat()


def _true_poses(
    path: ToolPath,
    demos: list[_Demo],
    t: np.ndarray,
    geo: SessionGeometry,
    net_kind: str = "flat",
    offsets: Mapping[str, np.ndarray] | None = None,
    grip: np.ndarray = GRIP_OFFSET,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Noise-free poses of the tracked pivots of effector, bottle and net at the (sorted) frame
    times, in the throw frame (pivot = body point + R ``offsets[key]``)."""
    state = path.evaluate(t)
    r_eff = euler_to_rotation(state[:, 3:])
    eff_pos = state[:, :3] - r_eff.apply(grip)
    eff_q = r_eff.as_quat()
    b_pos = state[:, :3].copy()  # in the gripper: bottle centre = grip point
    r_hand = r_eff * GRIP_ROTATION
    b_q = r_hand.as_quat()

    def window(a: float, b: float) -> slice:
        return slice(int(np.searchsorted(t, a, "left")), int(np.searchsorted(t, b, "left")))

    for d in (d.throw for d in demos):
        if d is None:
            continue
        f, c = d.flight, d.catch
        r0 = euler_to_rotation(path.evaluate(np.array([f.t0]))[0, 3:]) * GRIP_ROTATION
        m = window(f.t0, c.caught_time)
        b_pos[m], _ = f.state(t[m])
        b_q[m] = tumble(r0, d.omega, t[m] - f.t0).as_quat()
        r_catch = tumble(r0, d.omega, np.array([c.caught_time - f.t0]))
        settle_end = c.caught_time + c.settle_time
        m = window(c.caught_time, settle_end)
        b_pos[m] = c.position(t[m])
        s = _smoothstep((t[m] - c.caught_time) / c.settle_time)
        b_q[m] = _slerp_towards(r_catch, d.rest_rotation, s).as_quat()
        m = window(settle_end, d.grasp_time)
        b_pos[m] = c.rest_position
        b_q[m] = d.rest_rotation.as_quat()
        m = window(d.grasp_time, d.lift_time)
        s = _smoothstep((t[m] - d.grasp_time) / (d.lift_time - d.grasp_time))
        b_q[m] = _slerp_towards(d.rest_rotation, r_hand[m], s).as_quat()
    for key, pos, q in (("effector", eff_pos, eff_q), ("object", b_pos, b_q)):
        off = None if offsets is None else offsets.get(key)
        if off is not None and np.any(off):
            pos += Rotation.from_quat(q).apply(off)
    net = np.broadcast_to(np.asarray(geo.net_position, dtype=np.float64), (len(t), 3)).copy()
    slope = geo.net_plane(net_kind).slope
    q_net = [0.0, 0.0, 0.0, 1.0] if slope == 0 else Rotation.from_euler("y", slope).as_quat()
    net_q = np.tile(q_net, (len(t), 1))
    return {"effector": (eff_pos, eff_q), "object": (b_pos, b_q), "net": (net, net_q)}


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def _slerp_towards(r_from: Rotation, r_to: Rotation, s: np.ndarray) -> Rotation:
    """Per-sample slerp from ``r_from`` to ``r_to`` (single or per-sample) by fractions ``s``."""
    rel = (r_from.inv() * r_to).as_rotvec().reshape(-1, 3)
    return r_from * Rotation.from_rotvec(rel * np.asarray(s)[:, None])


@overload
def _vec(a: np.ndarray) -> list[float]: ...
@overload
def _vec(a: None) -> None: ...
def _vec(a: np.ndarray | None) -> list[float] | None:
    """A vector as a JSON list of floats (None stays None)."""
    return None if a is None else [float(x) for x in np.asarray(a).reshape(-1)]


def _demo_truth(d: _Demo) -> dict[str, Any]:
    """One demonstration's row of the truth file (None where an aborted one has nothing)."""
    th = d.throw
    row: dict[str, Any] = {
        "index": d.index,
        "rest_start": d.rest_start,
        "motion_start": d.motion_start,
        "release_time": d.release_time,
        "release_position": _vec(th.flight.p0) if th is not None else None,
        "release_velocity": _vec(th.flight.v0) if th is not None else None,
        "target": _vec(th.flight.crossing) if th is not None else None,
        "start_position": _vec(d.start_position),
        "start_yaw": d.start_yaw,
        "net_passed_time": th.catch.net_passed_time if th is not None else None,
        "aborted": d.kind == "aborted",
        "flight_occluded": d.kind == "flight_occluded",
        "kind": d.kind,
        # extras: the tracked tool body at release, the catch, the pick-up
        "effector_release_position": _vec(th.release_effector[0]) if th is not None else None,
        "effector_release_velocity": _vec(th.release_effector[1]) if th is not None else None,
        "caught_time": th.catch.caught_time if th is not None else None,
        "caught_position": _vec(th.catch.caught_position) if th is not None else None,
        "flight_time_to_target": th.flight.crossing_time if th is not None else None,
        "grasp_time": d.grasp_time,
        "drag_k": d.drag_k,
        "settled_time": th.catch.caught_time + th.catch.settle_time if th is not None else None,
        "rest_position": _vec(th.catch.rest_position) if th is not None else None,
        "window_start": None if d.window is None else d.window[0],
        "window_end": None if d.window is None else d.window[1],
        "valid": d.kind == "ok"
        and th is not None
        and (
            d.window is None or d.window[0] <= th.release_time < th.catch.caught_time < d.window[1]
        ),
        "tumble": None
        if th is None or th.tumble is None or d.drag_k is None
        else _tumble_truth(th, d.drag_k),
    }
    # the keys shared/tools/compare_truth.py reads (as independent_session.py writes them)
    row["start_time"] = d.motion_start
    row["status"] = "valid" if row["valid"] else ("cut" if d.kind == "ok" else d.kind)
    if th is not None and isinstance(th.catch, SlideCatch):
        row["slide_speed"] = th.catch.speed
        row["slide_time"] = th.catch.slide_time
    return row


def _truth(
    seed: int,
    style: str,
    n_demos: int,
    geo: SessionGeometry,
    bottle: Bottle,
    rate: float,
    demos: list[_Demo],
) -> TruthFile:
    """The truth-file dict written beside the recording (``<recording>.truth.json``): the
    ground truth of every demonstration and the settings of the session."""
    rows = [_demo_truth(d) for d in demos]
    return {
        "format": "mimic-truth",
        "version": 1,
        "seed": int(seed),
        "style": style,
        "n_demos": int(n_demos),
        "topics": dict(TOPICS),
        "datum_xy": list(geo.datum_xy),
        "datum_tolerance_xy": list(geo.datum_tolerance_xy),
        "target_plane_z": geo.plane_z,
        "throw_axis": "-x",
        "net_position": list(geo.net_position),
        "net_length": geo.net_length_m,
        "net_half_width": geo.net_half_width_m,
        "camera_rate_hz": float(rate),
        "grip_offset": _vec(GRIP_OFFSET),
        "bottle": bottle.to_dict(),
        "demos": rows,
    }


def _tumble_truth(th: _Throw, k0: float) -> dict[str, Any]:
    """A throw's tumble in the truth file (throw frame; :func:`_truth_to_world` maps it):
    angular velocity (rad/s), spin (rev/s), the body's orientation at release (x, y, z, w), eps
    of k0 (1 - eps cos 2 theta) and the time-mean k over the flight to the target plane."""
    tum = th.tumble
    assert tum is not None
    return {
        "omega": _vec(tum.omega),
        "spin_rev_s": tum.spin_rev_s,
        "release_orientation": _vec(tum.r0.as_quat()),
        "drag_variation": tum.eps,
        "drag_k_mean": mean_drag_k(th.flight, k0, tum),
    }


def _variation_truth(
    truth: TruthFile,
    geo: SessionGeometry,
    net: str,
    drag_k: float | tuple[float, float] | None,
    stamp_clock: str,
    clock_drift_ppm: float,
    true_rate: float,
    offsets: Mapping[str, np.ndarray],
) -> None:
    """Session-level truth of the variations (throw frame; :func:`_truth_to_world` maps it)."""
    plane = geo.net_plane(net)
    truth["net"] = {
        "kind": net,
        "slope_deg": math.degrees(plane.slope),
        "normal": _vec(plane.normal),
        "downhill": _vec(plane.downhill) if plane.slope else None,
        "catch_delay_s": None if geo.catch_delay_s is None else list(geo.catch_delay_s),
    }
    truth["drag_k"] = list(drag_k) if isinstance(drag_k, tuple) else drag_k
    truth["stamp_clock"] = stamp_clock
    truth["clock_drift_ppm"] = float(clock_drift_ppm)
    truth["camera_rate_true_hz"] = float(true_rate)
    truth["marker_offsets"] = {k: _vec(v) for k, v in offsets.items()}
    yaw, _, o = geo.world_transform()
    truth["world"] = {"yaw_deg": math.degrees(yaw), "offset": _vec(o)}


_POINTS = (
    "release_position",
    "target",
    "start_position",
    "effector_release_position",
    "caught_position",
    "rest_position",
)
_VECTORS = ("release_velocity", "effector_release_velocity")


def _truth_to_world(truth: TruthFile, yaw: float, m: np.ndarray, o: np.ndarray) -> None:
    """Map the truth's positions, velocities, yaws and axes from the throw frame to the world."""

    def point(v: list[float]) -> list[float]:
        return [float(x) for x in m @ np.asarray(v) + o]

    def vector(v: list[float]) -> list[float]:
        return [float(x) for x in m @ np.asarray(v)]

    for d in truth["demos"]:
        for key in _POINTS:
            d[key] = None if d[key] is None else point(d[key])
        for key in _VECTORS:
            d[key] = None if d[key] is None else vector(d[key])
        d["start_yaw"] = math.remainder(d["start_yaw"] + yaw, 2 * math.pi)
        tum = d.get("tumble")
        if tum is not None:
            tum["omega"] = vector(tum["omega"])
            r = Rotation.from_euler("z", yaw) * Rotation.from_quat(tum["release_orientation"])
            tum["release_orientation"] = [float(x) for x in r.as_quat()]
    truth["datum_xy"] = point([*truth["datum_xy"], 0.0])[:2]
    if abs(m[0, 1]) == 1.0:  # a quarter turn swaps the x and y tolerances
        truth["datum_tolerance_xy"] = truth["datum_tolerance_xy"][::-1]
    truth["net_position"] = point(truth["net_position"])
    truth["net"]["normal"] = vector(truth["net"]["normal"])
    downhill = truth["net"]["downhill"]  # None for a flat net
    truth["net"]["downhill"] = None if downhill is None else vector(downhill)
    ax, ay = (int(round(x)) for x in m[:2, :2] @ np.array([-1.0, 0.0]))
    truth["throw_axis"] = {(-1, 0): "-x", (1, 0): "+x", (0, 1): "+y", (0, -1): "-y"}[(ax, ay)]

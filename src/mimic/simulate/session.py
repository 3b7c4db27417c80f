"""A whole simulated throwing session: demonstrator, bottle, net, mocap transport, truth file.

Each demonstration: the tool rests in its holder at the datum (1-3 s), the demonstrator swings
(backswing, forward swing), opens the gripper at the release point with the velocity solved for
the sampled target (drag flight), follows through, walks to the net to pick the bottle up and
brings tool and bottle back to the datum. Aborted demonstrations swing without releasing; in
flight-occluded ones the bottle is not tracked from release until the net catches it.
Every random draw comes from one ``numpy.random.Generator(seed)``: the same seed gives the same
bits.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.errors import ConfigError, MimicError
from mimic.quaternions import continuous_hemisphere
from mimic.recording.model import BodyTrack
from mimic.simulate.bottle import (
    BottleModel,
    Flight,
    NetCatch,
    catch_on_net,
    simulate_flight,
    solve_release_velocity,
    tumble,
)
from mimic.simulate.human import (
    STYLES,
    Quintic,
    ThrowStyle,
    ToolPath,
    append_swing,
    euler_to_rotation,
    plan_swing,
    walk_duration,
)
from mimic.simulate.transport import (
    TransportConfig,
    frame_times,
    lost_frames,
    noisy_poses,
    record_times,
)

TOPICS = {
    "effector": "/mocap_node/TrashPickup/Odom",
    "object": "/mocap_node/Bottle/Odom",
    "net": "/mocap_node/CatchNet/Odom",
}
MOTIVE_NAMES = {"effector": "TrashPickup", "object": "Bottle", "net": "CatchNet"}
FORMATS = ("ros1", "ros2", "ros2-mcap", "motive-csv")

# Bottle centre in the tool frame while gripped (small offset, so the bottle in the holder also
# lies inside the datum box), and the bottle's orientation relative to the tool.
GRIP_OFFSET = np.array([0.025, 0.0, -0.06])
GRIP_ROTATION = Rotation.from_euler("x", 90, degrees=True)
LYING = Rotation.from_euler("y", 90, degrees=True)  # bottle axis horizontal on the net


@dataclass(frozen=True)
class SessionGeometry:
    """Where things are in the mocap world frame (defaults of ../notes session conventions)."""

    datum_xy: tuple[float, float] = (0.94, 0.32)
    datum_tolerance_xy: tuple[float, float] = (0.05, 0.05)
    datum_z: float = 1.0  # height of the tool resting in its holder
    plane_z: float = 0.0  # target plane (floor)
    net_position: tuple[float, float, float] = (-0.06, 0.32, 0.4)  # front edge, surface height
    net_length: float = 4.0  # along -x from the front edge
    net_half_width: float = 1.5  # in y


@dataclass
class SimulatedSession:
    """Simulator output after the mocap transport.

    ``tracks`` (key = topic) hold only the delivered samples (lost frames are not published);
    ``record_times`` the recorder's arrival time of each of those samples; ``frame_times`` the
    camera exposure grid and ``frame_index[topic]`` each delivered sample's frame number, from
    which :meth:`frame_grid_tracks` rebuilds a Motive-style export (NaN where lost).
    ``true_tracks`` are the noise-free poses on the frame grid (for tests and figures).
    """

    tracks: dict[str, BodyTrack]
    record_times: dict[str, np.ndarray]
    truth: dict[str, Any]
    frame_times: np.ndarray
    frame_index: dict[str, np.ndarray]
    true_tracks: dict[str, BodyTrack] = field(default_factory=dict)

    def frame_grid_tracks(self, names: Mapping[str, str] | None = None) -> list[BodyTrack]:
        """Tracks on the shared camera frame grid (exact frame times), NaN rows where lost;
        ``names`` maps topic -> body name (default: Motive rigid-body names)."""
        if names is None:
            rev = {v: k for k, v in self.truth["topics"].items()}
            names = {t: MOTIVE_NAMES.get(rev.get(t, ""), t) for t in self.tracks}
        out = []
        n = len(self.frame_times)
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
                    times=self.frame_times.copy(),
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
    release_time: float | None = None
    flight: Flight | None = None
    catch: NetCatch | None = None
    grasp_time: float | None = None
    lift_time: float | None = None
    omega: np.ndarray | None = None
    rest_rotation: Rotation | None = None
    release_effector: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def _rest_state(rng: np.random.Generator, style: ThrowStyle, geo: SessionGeometry) -> np.ndarray:
    """Grip state of the tool resting in its holder: datum +- 1 cm, yaw within the style."""
    yaw = float(rng.uniform(-style.yaw, style.yaw))
    eff = np.array(
        [
            geo.datum_xy[0] + rng.uniform(-0.01, 0.01),
            geo.datum_xy[1] + rng.uniform(-0.01, 0.01),
            geo.datum_z + rng.uniform(-0.01, 0.01),
        ]
    )
    grip = eff + Rotation.from_euler("z", yaw).apply(GRIP_OFFSET)
    return np.concatenate([grip, [yaw, 0.0, 0.0]])


def _effector_pose(path: ToolPath, t: np.ndarray) -> tuple[np.ndarray, Rotation]:
    """Effector (tracked tool body) positions and orientations from the grip-point path."""
    state = path.evaluate(np.atleast_1d(t))
    rot = euler_to_rotation(state[:, 3:])
    return state[:, :3] - rot.apply(GRIP_OFFSET), rot


def _effector_velocity(path: ToolPath, t: float, h: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Linear and angular (world) velocity of the effector at ``t`` (central differences)."""
    p, r = _effector_pose(path, np.array([t - h, t + h]))
    v = (p[1] - p[0]) / (2 * h)
    omega = (r[1] * r[0].inv()).as_rotvec() / (2 * h)
    return v, omega


def _sample_throw(
    rng: np.random.Generator,
    style: ThrowStyle,
    geo: SessionGeometry,
    start: np.ndarray,
    bottle: BottleModel,
) -> tuple[np.ndarray, np.ndarray, Flight, NetCatch]:
    """Target first, then a human release point and elevation, then the release velocity whose
    drag flight crosses the target plane at the target; resample until the flight passes the
    net's front edge, lands on the net and the speed is human-like (2.5-6.5 m/s)."""
    net = np.asarray(geo.net_position)
    d = float(rng.uniform(*style.distance))
    lateral = float(rng.uniform(-style.lateral, style.lateral))
    target = np.array([start[0] - d, start[1] + lateral, geo.plane_z])
    for _ in range(200):
        p_rel = np.array(
            [
                start[0] - rng.uniform(0.05, style.release_ahead),
                start[1] + lateral * rng.uniform(0.0, 0.15) + rng.uniform(-0.05, 0.05),
                rng.uniform(1.05, 1.5),
            ]
        )
        elevation = float(rng.uniform(*style.elevation))
        v = solve_release_velocity(p_rel, target, elevation, bottle, geo.plane_z)
        speed = float(np.linalg.norm(v))
        if not 2.5 <= speed <= 6.5:
            continue
        flight = simulate_flight(p_rel, v, bottle, geo.plane_z)
        catch = catch_on_net(
            flight,
            net[0],
            net[2],
            geo.net_length,
            geo.net_half_width,
            net[1],
            bottle.diameter / 2,
        )
        if catch is not None and catch.caught_time < flight.crossing_time:
            return p_rel, v, flight, catch
    raise MimicError(f"no human-like throw reaches target {target.round(3).tolist()}")


def simulate_session(
    n_demos: int,
    seed: int,
    style: str = "compact",
    *,
    aborted_fraction: float = 0.0,
    occluded_fraction: float = 0.0,
    camera_rate_hz: float = 120.0,
    dropout_rate: float = 0.002,
    occlusions_per_min: float = 0.0,
    position_noise_m: float = 0.0002,
    orientation_noise_rad: float = 0.002,
    epoch: float = 1_700_000_000.0,
    geometry: SessionGeometry | None = None,
    bottle: BottleModel | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimulatedSession:
    """Simulate ``n_demos`` demonstrations of ``style`` ("compact" or "wide") with ``seed``.

    Returns the mocap output after transport plus the truth dict (schema of the truth file).
    ``progress(done, total)`` is called after each demonstration.
    """
    if style not in STYLES:
        raise ConfigError(f"unknown style {style!r} (choose from {', '.join(STYLES)})")
    if n_demos < 1:
        raise ConfigError("n_demos must be at least 1")
    for name, f in (
        ("aborted_fraction", aborted_fraction),
        ("occluded_fraction", occluded_fraction),
        ("dropout_rate", dropout_rate),
    ):
        if not 0.0 <= f <= 1.0:
            raise ConfigError(f"{name} must lie in [0, 1], got {f}")
    if aborted_fraction + occluded_fraction > 1.0:
        raise ConfigError("aborted_fraction + occluded_fraction must not exceed 1")
    if camera_rate_hz <= 0:
        raise ConfigError("camera_rate_hz must be positive")
    geo = geometry or SessionGeometry()
    bottle = bottle or BottleModel()
    sty = STYLES[style]
    rng = np.random.default_rng(seed)
    transport = TransportConfig(
        camera_rate_hz=camera_rate_hz,
        dropout_rate=dropout_rate,
        occlusions_per_min=occlusions_per_min,
        position_noise_m=position_noise_m,
        orientation_noise_rad=orientation_noise_rad,
    )

    # which demonstrations are aborted / flight-occluded (exact counts, random positions)
    n_ab = int(round(aborted_fraction * n_demos))
    n_oc = min(int(round(occluded_fraction * n_demos)), n_demos - n_ab)
    order = rng.permutation(n_demos)
    kinds = np.array(["ok"] * n_demos, dtype=object)
    kinds[order[:n_ab]] = "aborted"
    kinds[order[n_ab : n_ab + n_oc]] = "flight_occluded"

    state = _rest_state(rng, sty, geo)
    path = ToolPath([Quintic(epoch - 1.0, epoch, state, state)])  # at rest when recording starts
    demos: list[_Demo] = []
    for i in range(n_demos):
        rest_start = path.end_time
        path.hold(float(rng.uniform(1.2, 3.0)))
        start_eff, _ = _effector_pose(path, np.array([path.end_time]))
        demo = _Demo(i, str(kinds[i]), rest_start, path.end_time, start_eff[0], float(state[3]))
        p_rel, v_rel, flight, catch = _sample_throw(rng, sty, geo, start_eff[0], bottle)
        rel_euler = np.array(
            [state[3] * rng.uniform(0.2, 0.5), rng.uniform(0.15, 0.5), rng.uniform(-0.1, 0.1)]
        )
        plan = plan_swing(rng, state, p_rel, v_rel, rel_euler)
        _, t_rel, _ = append_swing(path, plan)
        next_state = _rest_state(rng, sty, geo)
        if demo.kind == "aborted":
            path.hold(float(rng.uniform(0.3, 0.8)))
            dist = float(np.linalg.norm(next_state[:3] - path.end_state()[:3]))
            path.move(walk_duration(rng, dist), next_state)
        else:
            flight.t0 = t_rel
            catch.net_passed_time += t_rel
            catch.caught_time += t_rel
            demo.release_time = t_rel
            demo.flight, demo.catch = flight, catch
            demo.release_effector = (
                _effector_pose(path, np.array([t_rel]))[0][0],
                *_effector_velocity(path, t_rel),
            )
            # bottle spin: the hand's angular velocity plus a tumble about an axis across it
            r_rel = euler_to_rotation(plan.release[3:]) * GRIP_ROTATION
            axis_b = np.array([math.cos(a := rng.uniform(0, 2 * math.pi)), math.sin(a), 0.0])
            spin = r_rel.apply(axis_b)[0] * rng.uniform(4.0, 12.0)
            demo.omega = demo.release_effector[2] + spin
            demo.rest_rotation = Rotation.from_euler("z", rng.uniform(-math.pi, math.pi)) * LYING
            # watch, walk to the bottle (not before it has settled), pick it up, walk back
            rest_b = catch.rest_position
            above = np.concatenate(
                [rest_b + [0.0, 0.0, 0.08], [rng.uniform(-0.3, 0.3), rng.uniform(0.2, 0.5), 0.0]]
            )
            dist = float(np.linalg.norm(above[:3] - path.end_state()[:3]))
            walk = walk_duration(rng, dist)
            watch = float(rng.uniform(0.2, 0.6))
            settled = catch.caught_time + catch.settle_time + 0.3
            watch = max(watch, settled - (path.end_time + walk))
            path.hold(watch)
            path.move(walk, above, bob=float(rng.uniform(0.01, 0.025)))
            path.move(float(rng.uniform(0.3, 0.5)), np.concatenate([rest_b, above[3:]]))
            path.hold(float(rng.uniform(0.3, 0.6)))
            demo.grasp_time = path.end_time
            lifted = np.concatenate([rest_b + [0.0, 0.0, 0.15], above[3:]])
            path.move(float(rng.uniform(0.35, 0.5)), lifted)
            demo.lift_time = path.end_time
            dist = float(np.linalg.norm(next_state[:3] - lifted[:3]))
            path.move(walk_duration(rng, dist), next_state, bob=float(rng.uniform(0.01, 0.025)))
        state = next_state
        demos.append(demo)
        if progress is not None:
            progress(i + 1, n_demos)
    path.hold(0.6)  # back at the datum, shorter than a dwell: no further demonstration
    t_end = path.end_time + 0.2
    path.hold(0.2)

    frames = frame_times(epoch, t_end, camera_rate_hz)
    true = _true_poses(path, demos, frames, geo)
    truth = _truth(seed, style, n_demos, geo, bottle, camera_rate_hz, demos)
    truth["start_time"] = float(frames[0])
    truth["duration_s"] = float(frames[-1] - frames[0])

    tracks: dict[str, BodyTrack] = {}
    rec: dict[str, np.ndarray] = {}
    index: dict[str, np.ndarray] = {}
    true_tracks: dict[str, BodyTrack] = {}
    arrival = record_times(rng, frames, transport)
    for j, (key, (pos, quat)) in enumerate(true.items()):
        topic = TOPICS[key]
        quat = continuous_hemisphere(quat)
        true_tracks[topic] = BodyTrack(topic, frames, pos, quat, topic=topic)
        lost = lost_frames(rng, frames, transport)
        if key == "object":
            for d in demos:
                if d.kind == "flight_occluded":
                    lost |= (frames >= d.release_time) & (frames <= d.catch.caught_time)
        npos, nquat = noisy_poses(rng, pos, quat, transport)
        stamps = frames + rng.normal(0.0, transport.stamp_jitter_s, len(frames))
        keep = np.nonzero(~lost)[0]
        tracks[topic] = BodyTrack(
            topic,
            stamps[keep],
            npos[keep],
            nquat[keep],
            topic=topic,
            msgtype="nav_msgs/msg/Odometry",
            format="simulated",
        )
        rec[topic] = arrival[keep] + j * transport.burst_spacing_s
        index[topic] = keep
    return SimulatedSession(tracks, rec, truth, frames, index, true_tracks)


def _true_poses(
    path: ToolPath, demos: list[_Demo], t: np.ndarray, geo: SessionGeometry
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Noise-free poses of effector, bottle and net at the (sorted) frame times."""
    state = path.evaluate(t)
    r_eff = euler_to_rotation(state[:, 3:])
    eff_pos = state[:, :3] - r_eff.apply(GRIP_OFFSET)
    eff_q = r_eff.as_quat()
    b_pos = state[:, :3].copy()  # in the gripper: bottle centre = grip point
    r_hand = r_eff * GRIP_ROTATION
    b_q = r_hand.as_quat()

    def window(a: float, b: float) -> slice:
        return slice(int(np.searchsorted(t, a, "left")), int(np.searchsorted(t, b, "left")))

    for d in demos:
        if d.flight is None:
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
    net = np.broadcast_to(np.asarray(geo.net_position, dtype=np.float64), (len(t), 3)).copy()
    net_q = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    return {"effector": (eff_pos, eff_q), "object": (b_pos, b_q), "net": (net, net_q)}


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def _slerp_towards(r_from: Rotation, r_to: Rotation, s: np.ndarray) -> Rotation:
    """Per-sample slerp from ``r_from`` to ``r_to`` (single or per-sample) by fractions ``s``."""
    rel = (r_from.inv() * r_to).as_rotvec().reshape(-1, 3)
    return r_from * Rotation.from_rotvec(rel * np.asarray(s)[:, None])


def _vec(a: np.ndarray | None) -> list[float] | None:
    return None if a is None else [float(x) for x in np.asarray(a).reshape(-1)]


def _truth(
    seed: int,
    style: str,
    n_demos: int,
    geo: SessionGeometry,
    bottle: BottleModel,
    rate: float,
    demos: list[_Demo],
) -> dict[str, Any]:
    """The truth-file dict (schema of ../notes/session.md, plus a few documented extras)."""
    rows = []
    for d in demos:
        thrown = d.flight is not None
        row: dict[str, Any] = {
            "index": d.index,
            "rest_start": d.rest_start,
            "motion_start": d.motion_start,
            "release_time": d.release_time,
            "release_position": _vec(d.flight.p0) if thrown else None,
            "release_velocity": _vec(d.flight.v0) if thrown else None,
            "target": _vec(d.flight.crossing) if thrown else None,
            "start_position": _vec(d.start_position),
            "start_yaw": d.start_yaw,
            "net_passed_time": d.catch.net_passed_time if thrown else None,
            "aborted": d.kind == "aborted",
            "flight_occluded": d.kind == "flight_occluded",
            "kind": d.kind,
            # extras: the tracked tool body at release, the catch, the pick-up
            "effector_release_position": _vec(d.release_effector[0]) if thrown else None,
            "effector_release_velocity": _vec(d.release_effector[1]) if thrown else None,
            "caught_time": d.catch.caught_time if thrown else None,
            "caught_position": _vec(d.catch.caught_position) if thrown else None,
            "flight_time_to_target": d.flight.crossing_time if thrown else None,
            "grasp_time": d.grasp_time,
        }
        rows.append(row)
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
        "net_length": geo.net_length,
        "net_half_width": geo.net_half_width,
        "camera_rate_hz": float(rate),
        "grip_offset": _vec(GRIP_OFFSET),
        "bottle": bottle.to_dict(),
        "demos": rows,
    }


def truth_path(out: str | Path) -> Path:
    """``<out>.truth.json`` beside the recording (a bag folder's name without trailing slash)."""
    p = Path(out)
    return p.with_name(p.name + ".truth.json")


def simulate_to_file(
    out: str | Path,
    n_demos: int,
    seed: int,
    style: str = "compact",
    fmt: str = "ros1",
    msgtype: str = "nav_msgs/msg/Odometry",
    **options: Any,
) -> dict[str, Any]:
    """Simulate a session and write it as ``fmt`` ("ros1", "ros2", "ros2-mcap", "motive-csv")
    to ``out``, plus ``<out>.truth.json``; return the truth dict.

    Bags get one nav_msgs/Odometry message per delivered sample (lost frames are not
    published) with the transport's record times; a Motive CSV export has every body on the
    shared frame grid with empty cells where tracking was lost. ``msgtype`` picks the bag message
    type (nav_msgs/msg/Odometry as mocap_optitrack, geometry_msgs/msg/PoseStamped, ...);
    ``options`` go to :func:`simulate_session`.
    """
    from mimic.io_utils import write_json_atomic

    if fmt not in FORMATS:
        raise ConfigError(f"unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    out = Path(out)
    if fmt == "motive-csv":
        options.setdefault("epoch", 0.0)  # Motive's Time column counts from the take's start
    session = simulate_session(n_demos, seed, style, **options)
    truth = session.truth
    if fmt == "motive-csv":
        from mimic.recording.motive_csv import write_motive_csv

        write_motive_csv(out, session.frame_grid_tracks(), frame_rate=truth["camera_rate_hz"])
        truth["topics"] = {k: MOTIVE_NAMES[k] for k in TOPICS}
    else:
        from mimic.recording.rosbag_write import write_bag

        write_bag(
            out,
            list(session.tracks.values()),
            fmt=fmt,
            msgtype=msgtype,
            record_times=session.record_times,
        )
    truth["recording"] = {"path": out.name, "format": fmt}
    if fmt != "motive-csv":
        truth["recording"]["msgtype"] = msgtype
    write_json_atomic(truth_path(out), truth)
    return truth

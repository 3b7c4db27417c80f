"""Named families of simulated sessions: the variations real sessions have, for benchmarks.

Each family is a dict of :class:`~mimic.mocap_sim.config.SimConfig` keys plus the recording
format it prefers (``fmt``: used when the output's suffix does not decide) and, for some, the
bodies' topics (``topics``). ``SimConfig(family="arrival")`` simulates one
(:func:`resolve_family`: the keys the config sets itself override the family's), as does
``mimic simulate OUT --family arrival``; ``family_options(name)`` gives the keywords of
:func:`mimic.mocap_sim.simulate_to_file`. Every family gives physically valid throws (truth
targets exact on the drag ODE).

- ``default``: the reference session, like the real recordings (ROS 1 Odometry at 120 Hz,
  exposure stamps, one k = 0.168 1/m, flat net at z = 0.4 settling in ~0.1 s, datum (0.94, 0.32),
  throws along -x).
- ``arrival``: like the session that broke pre-processing once: ROS 1 PoseStamped at 120 Hz,
  header stamps at arrival (bursts 20 us apart, stalls), per-throw k 0.10-0.16, a chute net
  (front edge at z = 0.85, falling away at 20 deg) catching the bottle before the target plane,
  which then slides down it at 0.8-2 m/s for 0.3-1 s.
- ``short-slide``: 240 Hz ROS 2 (sqlite3) Odometry, arrival stamps, k 0.05-0.30, a steep (75 deg)
  backstop close to the thrower, so visible flights last only 0.15-0.3 s, then a slide down.
- ``rotated``: datum at (-1.2, 2.0), throws along +y, 60 Hz ROS 2 MCAP Odometry, 1 cm marker
  offsets, 1 mm position noise, k 0.05-0.30, wide style, a net that gives way (drop).
- ``fast``: 360 Hz ROS 1 PoseStamped, arrival stamps with a camera clock 50 ppm fast,
  k 0.05-0.30.
- ``paper``: the paper authors' published session as PAPER.md's last section measures it: ROS 1
  Odometry on mocap_optitrack's topics, throws along -x and a little -y (style ``paper``);
  frames delivered in bursts 10-50 ms apart and forward-filled onto a 100 Hz grid (~26 distinct
  poses per second, repeats bit-identical); one 1.5 s window per throw starting 0-0.4 s before
  the motion, gaps between windows; the bottle held 0.20 m from the tool's origin; a steep
  backstop 0.15-0.34 s (median ~0.27 s) of flight after release; one bottle, so per-throw k
  lognormal with quartiles 0.27 and 0.33 1/m (median 0.30: the session's inverse-variance
  k 0.30 +- 0.02; the fits' IQR 0.15-0.54 is mostly their own error, s.e. ~0.16 a throw);
  5 % aborted and 5 % flight-occluded throws.
- ``tumbling``: the default session with a tumbling bottle (:mod:`mimic.mocap_sim.tumble`):
  1-3 rev/s about a random axis, k (0.10-0.30 per throw) varying +-30-50 % with the attitude,
  the tracked pivot 2-4 cm off the centre of mass.
"""

from __future__ import annotations

import copy
from typing import Any

from mimic.config import StrictModel
from mimic.errors import ConfigError
from mimic.mocap_sim.config import SessionGeometry, SimConfig

POSE = "geometry_msgs/msg/PoseStamped"
ODOM = "nav_msgs/msg/Odometry"
#: mocap_optitrack's PoseStamped topics
POSE_TOPICS = {
    "effector": "/mocap_node/TrashPickup/pose",
    "object": "/mocap_node/Bottle/pose",
    "net": "/mocap_node/CatchNet/pose",
}

FAMILIES: dict[str, dict[str, Any]] = {
    "default": {"style": "compact", "fmt": "ros1", "msgtype": ODOM},
    "arrival": {
        "style": "compact",
        "fmt": "ros1",
        "msgtype": POSE,
        "topics": POSE_TOPICS,
        "camera_rate_hz": 120.0,
        "stamp_clock": "arrival",
        "drag_k": (0.10, 0.16),
        "net": "slide",
        "geometry": SessionGeometry(
            net_position=(0.0, 0.32, 0.85), net_slope_deg=-20.0, net_length_m=2.4
        ),
    },
    "short-slide": {
        "style": "compact",
        "fmt": "ros2",
        "msgtype": ODOM,
        "camera_rate_hz": 240.0,
        "stamp_clock": "arrival",
        "drag_k": (0.05, 0.30),
        "net": "slide",
        "geometry": SessionGeometry(
            net_position=(0.5, 0.32, 0.3),
            net_slope_deg=75.0,
            net_length_m=3.0,
            catch_delay_s=(0.15, 0.3),
        ),
    },
    "rotated": {
        "style": "wide",
        "fmt": "ros2-mcap",
        "msgtype": ODOM,
        "camera_rate_hz": 60.0,
        "marker_offset_m": 0.01,
        "position_noise_m": 0.001,
        "drag_k": (0.05, 0.30),
        "net": "drop",
        "geometry": SessionGeometry(throw_axis="+y", world_datum_xy=(-1.2, 2.0)),
    },
    "fast": {
        "style": "compact",
        "fmt": "ros1",
        "msgtype": POSE,
        "topics": POSE_TOPICS,
        "camera_rate_hz": 360.0,
        "stamp_clock": "arrival",
        "clock_drift_ppm": 50.0,
        "drag_k": (0.05, 0.30),
    },
    "paper": {
        "style": "paper",
        "fmt": "ros1",
        "msgtype": ODOM,
        "camera_rate_hz": 120.0,
        "drag_k": (0.27, 0.33),
        "drag_k_distribution": "lognormal",
        "net": "slide",
        "geometry": SessionGeometry(
            net_position=(0.3, 0.32, 0.3),
            net_slope_deg=75.0,
            net_length_m=3.0,
            catch_delay_s=(0.09, 0.34),
        ),
        "grip_distance_m": 0.2,
        "forward_fill_hz": 100.0,
        "burst_interval_s": (0.01, 0.05),
        "window_s": 1.5,
        "window_lead_s": (0.0, 0.4),
        "aborted_fraction": 0.05,
        "occluded_fraction": 0.05,
    },
    "tumbling": {
        "style": "compact",
        "fmt": "ros1",
        "msgtype": ODOM,
        "drag_k": (0.10, 0.30),
        "tumbling": True,
    },
}


def family_options(name: str) -> dict[str, Any]:
    """A copy of family ``name``'s :func:`simulate_to_file` keywords (ConfigError if unknown)."""
    try:
        return copy.deepcopy(FAMILIES[name])
    except KeyError:
        raise ConfigError(
            f"unknown session family {name!r} (choose from {', '.join(FAMILIES)})"
        ) from None


#: the keys of a family that are not SimConfig keys: how the session is written
_FILE_KEYS = ("fmt", "topics")
#: keys whose None means "the default": a None given does not override the family's value
_NONE_IS_UNSET = ("drag_k", "grip_distance_m")


def family_format(name: str | None) -> str | None:
    """The recording format family ``name`` prefers (None: no family)."""
    return None if name is None else family_options(name).get("fmt")


def family_topics(name: str | None) -> dict[str, str] | None:
    """The topics of family ``name``'s bodies, where it names them (else None: the default)."""
    return None if name is None else family_options(name).get("topics")


def _set_fields(model: StrictModel) -> dict[str, Any]:
    return {k: getattr(model, k) for k in model.model_fields_set}


def resolve_family(config: SimConfig) -> SimConfig:
    """``config`` with its family's settings under the keys ``config`` sets itself (those of
    ``[geometry]`` key by key); ``config`` itself without a family. Idempotent: the resolved
    config sets the family's keys, so resolving it again changes nothing."""
    if config.family is None:
        return config
    family = family_options(config.family)
    for key in _FILE_KEYS:
        family.pop(key, None)
    own = {
        k: v
        for k, v in _set_fields(config).items()
        if k != "geometry" and not (k in _NONE_IS_UNSET and v is None)
    }
    base = family.pop("geometry", None) or SessionGeometry()
    geometry = {**_set_fields(base), **_set_fields(config.geometry)}
    return SimConfig.model_validate(
        {**family, **own, "geometry": SessionGeometry.model_validate(geometry)}
    )

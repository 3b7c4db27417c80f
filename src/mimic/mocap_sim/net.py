"""Catch nets: where a drag flight is stopped, and how the bottle moves on the net until it rests.

All in the throw frame (throws along -x, z up). The net is a plane through its front edge, the
line ``x = net_x, z = net_z``, extending ``length`` away from the thrower at ``slope`` rad: 0 is a
flat, horizontal net (as :func:`mimic.mocap_sim.bottle.catch_on_net`), ``slope > 0`` a backstop
rising away from the thrower (a caught bottle slides back down towards the front edge),
``slope < 0`` a chute falling away (it slides on, away from the thrower). Its unit normal is
``n = (sin a, 0, cos a)``, the direction along it away from the front edge ``w = (-cos a, 0,
sin a)``. The bottle (centre ``radius`` off the surface) is caught at the first time its centre
comes within ``radius`` of the plane after passing the front edge, if that point lies on the net
(coordinate along ``w`` in ``0..length``, ``|y - net_y| <= half_width``).

What happens after the touch (three kinds, each with ``position(t)``, ``rest_position`` and
``settle_time`` like :class:`mimic.mocap_sim.bottle.NetCatch`, the ``flat`` kind):

* ``slide`` (:class:`SlideCatch`): the fabric takes the normal velocity; the tangential velocity
  relaxes (time constant ``tau``) to a slide down the slope at a roughly constant speed ``V``
  (kinetic friction ~ tan a balances gravity along the slope) with a small ripple
  ``V (1 + r sin(omega s + phi))``; after ``slide_time`` the bottle reaches the pocket and stops
  with a constant deceleration over ``stop_time``. Closed form in time; continuous velocity.
* ``drop`` (:class:`DropCatch`): the net gives way: a small rebound ``bounce_speed`` up, then a
  fall with a non-ballistic acceleration ``fall_acc < g`` (the fabric brakes it) by ``fall_depth``
  below the touch point, a constant-deceleration stop over ``stop_time``; the horizontal velocity
  decays exponentially (``tau``) meanwhile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mimic.mocap_sim.bottle import Flight, NetCatch, catch_on_net
from mimic.mocap_sim.plane import DEFAULT_SLOPE_DEG, NET_KINDS, NetPlane
from mimic.physics import GRAVITY

__all__ = [
    "DEFAULT_SLOPE_DEG",
    "NET_KINDS",
    "Catch",
    "DropCatch",
    "NetPlane",
    "SlideCatch",
    "catch_bottle",
    "touch_net",
]


def touch_net(flight: Flight, net: NetPlane, radius: float) -> tuple[float, float] | None:
    """(front-edge passing time, touch time), both since release, or None when the flight passes
    below the edge, beside the net or beyond its far end."""
    t_pass = flight.first_time(lambda p, v: p[0] - net.net_x)
    if t_pass is None:
        return None
    n = net.normal

    def gap(p: np.ndarray, _v: np.ndarray | None) -> np.ndarray:
        return (p[0] - net.net_x) * n[0] + (p[2] - net.net_z) * n[2] - radius

    p_pass, _ = flight.state(np.array([flight.t0 + t_pass]))
    if gap(p_pass[0], None) <= 0:
        return None
    t_catch = flight.first_time(gap, lo=t_pass)
    if t_catch is None:
        return None
    pc, _ = flight.state(np.array([flight.t0 + t_catch]))
    u = net.coordinate(pc[0])
    if u < 0 or u > net.length or abs(pc[0, 1] - net.net_y) > net.half_width:
        return None
    return t_pass, t_catch


@dataclass
class SlideCatch:
    """A bottle caught by an inclined net that slides down it at a roughly constant speed."""

    net_passed_time: float
    caught_time: float
    caught_position: np.ndarray
    caught_velocity: np.ndarray
    downhill: np.ndarray  # unit vector down the slope (in the surface)
    speed: float  # V, m/s
    slide_time: float  # s of the slide after the touch
    stop_time: float  # s of the constant-deceleration stop that ends it
    ripple: float = 0.03  # relative amplitude of the speed ripple
    ripple_omega: float = 12.0  # rad/s
    ripple_phase: float = 0.0
    tau: float = 0.04  # s, relaxation of the tangential touch velocity to the slide
    tangential_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def settle_time(self) -> float:
        return self.slide_time + self.stop_time

    def _slide(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities [N, 3] at ``s`` seconds after the touch (slide phase)."""
        s = np.asarray(s, dtype=np.float64)[:, None]
        V, u, tau = self.speed, self.downhill, self.tau
        w, ph, r = self.ripple_omega, self.ripple_phase, self.ripple
        d = self.tangential_velocity - V * u
        e = np.exp(-s / tau)
        along = V * s - (V * r / w) * (np.cos(w * s + ph) - math.cos(ph))
        p = self.caught_position + along * u + d * tau * (1.0 - e)
        v = V * (1.0 + r * np.sin(w * s + ph)) * u + d * e
        return p, v

    def position(self, t: np.ndarray) -> np.ndarray:
        """Position [N, 3] at absolute times ``t`` (clipped to the settle window)."""
        s = np.clip(np.asarray(t, dtype=np.float64) - self.caught_time, 0.0, self.settle_time)
        p, _ = self._slide(np.minimum(s, self.slide_time))
        stop = s > self.slide_time
        if stop.any():
            p_end, v_end = self._slide(np.array([self.slide_time]))
            q = (s[stop] - self.slide_time)[:, None]
            p[stop] = p_end + v_end * (q - q * q / (2.0 * self.stop_time))
        return p

    @property
    def rest_position(self) -> np.ndarray:
        return self.position(np.array([self.caught_time + self.settle_time]))[0]


@dataclass
class DropCatch:
    """A bottle the net gives way under: small rebound, braked fall, stop; then at rest."""

    net_passed_time: float
    caught_time: float
    caught_position: np.ndarray
    caught_velocity: np.ndarray
    bounce_speed: float  # m/s up right after the touch
    fall_acc: float  # m/s^2 downwards, < g
    fall_depth: float  # m below the touch point where the braked fall ends
    stop_time: float  # s of the constant-deceleration stop
    tau: float = 0.08  # s, decay of the horizontal velocity
    hold: float = 0.3  # s after the stop until ``settle_time``

    @property
    def fall_time(self) -> float:
        vb, a = self.bounce_speed, self.fall_acc
        return (vb + math.sqrt(vb * vb + 2.0 * a * self.fall_depth)) / a

    @property
    def settle_time(self) -> float:
        return self.fall_time + self.stop_time + self.hold

    def position(self, t: np.ndarray) -> np.ndarray:
        """Position [N, 3] at absolute times ``t`` (clipped to the settle window)."""
        s = np.clip(np.asarray(t, dtype=np.float64) - self.caught_time, 0.0, self.settle_time)
        p = np.empty((len(s), 3))
        decay = 1.0 - np.exp(-s / self.tau)
        p[:, :2] = self.caught_position[:2] + self.caught_velocity[:2] * self.tau * decay[:, None]
        tf, vb, a = self.fall_time, self.bounce_speed, self.fall_acc
        sf = np.minimum(s, tf)
        z = self.caught_position[2] + vb * sf - 0.5 * a * sf * sf
        vf = vb - a * tf
        q = np.clip(s - tf, 0.0, self.stop_time)
        z += vf * (q - q * q / (2.0 * self.stop_time))
        p[:, 2] = z
        return p

    @property
    def rest_position(self) -> np.ndarray:
        return self.position(np.array([self.caught_time + self.settle_time]))[0]


Catch = NetCatch | SlideCatch | DropCatch


def catch_bottle(
    kind: str,
    flight: Flight,
    net: NetPlane,
    radius: float,
    rng: np.random.Generator,
) -> Catch | None:
    """The net's catch of ``flight`` (times absolute, i.e. since release when ``flight.t0`` = 0)
    for net ``kind`` ("flat", "slide", "drop"), drawing the slide / drop parameters from ``rng``;
    None when the net misses the flight or (slide) the bottle would slide off its front edge."""
    if kind == "flat" and net.slope == 0.0:
        return catch_on_net(
            flight, net.net_x, net.net_z, net.length, net.half_width, net.net_y, radius
        )
    hit = touch_net(flight, net, radius)
    if hit is None:
        return None
    t_pass, t_catch = hit
    pc, vc = flight.state(np.array([flight.t0 + t_catch]))
    pc, vc = pc[0], vc[0]
    common = dict(
        net_passed_time=flight.t0 + t_pass,
        caught_time=flight.t0 + t_catch,
        caught_position=pc,
        caught_velocity=vc,
    )
    if kind == "flat":
        return NetCatch(**common)
    if kind == "drop":
        return DropCatch(
            **common,
            bounce_speed=float(rng.uniform(0.1, 0.3) * abs(vc[2])),
            fall_acc=float(rng.uniform(0.3, 0.6) * GRAVITY),
            fall_depth=float(rng.uniform(0.08, 0.3)),
            stop_time=float(rng.uniform(0.05, 0.1)),
        )
    if kind != "slide":
        raise ValueError(f"unknown net kind {kind!r}")
    if net.slope == 0:
        raise ValueError("a slide net needs a slope")
    n = net.normal
    v_t = vc - (vc @ n) * n
    downhill = net.downhill
    tau = 0.04
    # room down the slope to the net's end (the front edge of a backstop, the far end of a
    # chute); the touch velocity first carries the bottle about v_t tau further
    u = net.coordinate(pc)
    room = (u if net.slope > 0 else net.length - u) - float(v_t @ downhill) * tau - 0.03
    # slide 0.3-1.0 s at 0.8-2 m/s, as far as that room allows
    stop_time = float(rng.uniform(0.08, 0.15))
    v_max = min(2.0, room / (1.05 * (0.3 + 0.5 * stop_time)))
    if v_max < 0.8:
        return None
    speed = float(rng.uniform(0.8, v_max))
    t_max = min(1.0, room / (1.05 * speed) - 0.5 * stop_time)
    slide_time = float(rng.uniform(0.3, t_max))
    c = SlideCatch(
        **common,
        downhill=downhill,
        speed=speed,
        slide_time=slide_time,
        stop_time=stop_time,
        ripple=float(rng.uniform(0.02, 0.05)),
        ripple_omega=float(rng.uniform(2.0, 4.0) * 2 * math.pi),
        ripple_phase=float(rng.uniform(0.0, 2 * math.pi)),
        tau=tau,
        tangential_velocity=v_t,
    )
    rest = c.rest_position
    if not 0 <= net.coordinate(rest) <= net.length or abs(rest[1] - net.net_y) > net.half_width:
        return None
    return c

"""A human-like reference throw as a Cartesian plan (for tests, benchmarks and trying a config).

Mocap axes (z up, throw along -x), relative to the motion start, 100 Hz. The tool path is a chain
of quintic (minimum-jerk) segments, continuous in position, velocity and acceleration: rest ->
backswing (level, behind the start, wrist cocked back) -> forward swing up to the release point
with the release velocity (speed ``release_speed`` at ``elevation_deg``) and a wrist flick ->
follow-through braking to rest -> hold. The release signal is 0 before the release waypoint
and 1 from it.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.features import DT
from mimic.plan import CartesianPlan


def _quintic(t, t0, t1, p0, p1, v0, v1, a0, a1) -> np.ndarray:
    """Quintic with boundary value/rate/acceleration, evaluated at ``t`` in [t0, t1]: [n, d]."""
    h = t1 - t0
    p0, p1, v0, v1, a0, a1 = (np.asarray(x, dtype=np.float64) for x in (p0, p1, v0, v1, a0, a1))
    d = p1 - p0
    c = np.stack(
        [
            p0,
            v0,
            a0 / 2,
            (20 * d - (8 * v1 + 12 * v0) * h - (3 * a0 - a1) * h**2) / (2 * h**3),
            (-30 * d + (14 * v1 + 16 * v0) * h + (3 * a0 - 2 * a1) * h**2) / (2 * h**4),
            (12 * d - 6 * (v1 + v0) * h - (a0 - a1) * h**2) / (2 * h**5),
        ]
    )
    s = (np.asarray(t, dtype=np.float64) - t0)[:, None]
    return sum(c[k][None, :] * s**k for k in range(6))


def reference_throw(
    release_speed: float = 2.5,
    elevation_deg: float = 35.0,
    backswing: float = 0.25,
    forward: float = 0.2,
    rise: float = 0.45,
    backswing_s: float = 0.55,
    follow_s: float = 0.3,
    hold_s: float = 0.1,
    cock_deg: float = 28.0,
    flick_deg: float = 15.0,
    target_distance: float = 1.6,
    target_drop: float = 1.0,
) -> CartesianPlan:
    """Reference throw plan shaped like the demonstrations of a simulated compact session.

    The tool swings ``backswing`` m back (level) while the wrist cocks back ``cock_deg``, then
    forward and up to the release point ``forward`` m ahead of and ``rise`` m above the start,
    reaching it with speed ``release_speed`` at ``elevation_deg`` and the wrist flicked
    ``flick_deg`` forward; the forward swing lasts ``2 L / release_speed`` for its straight-line
    length L (a quintic from rest to speed v with zero end acceleration covers about half the
    distance it would at constant speed).
    """
    e = np.radians(elevation_deg)
    u = np.array([-np.cos(e), 0.0, np.sin(e)])  # release direction, throw axis -x
    v_rel = release_speed * u
    back = np.array([backswing, 0.0, 0.0])
    release = np.array([-forward, 0.0, rise])
    length = float(np.linalg.norm(release - back))
    t_fwd = 2.0 * length / release_speed
    follow = release + v_rel * follow_s * 0.4
    t_b, t_r = backswing_s, backswing_s + t_fwd
    t_f = t_r + follow_s
    t_end = t_f + hold_s
    n = int(round(t_end / DT)) + 1
    times = np.arange(n) * DT
    # state: x, y, z, pitch (rad; positive tips the tool forward, toward the throw)
    cock, flick = np.radians(cock_deg), np.radians(flick_deg)
    z4 = np.zeros(4)
    p_back = np.r_[back, -cock]
    p_rel = np.r_[release, flick]
    p_fol = np.r_[follow, flick + 0.5 * (flick + cock)]
    v_r = np.r_[v_rel, 2.0 * (flick + cock) / t_fwd]
    a_back = np.r_[3.0 * (release - back) / length, 0.0]
    state = np.empty((n, 4))
    segs = [
        (0.0, t_b, z4, p_back, z4, z4, z4, a_back),
        (t_b, t_r, p_back, p_rel, z4, v_r, a_back, z4),
        (t_r, t_f, p_rel, p_fol, v_r, z4, z4, z4),
    ]
    for t0, t1, *bc in segs:
        m = (times >= t0 - 1e-12) & (times < t1 - 1e-12)
        state[m] = _quintic(times[m], t0, t1, *bc)
    state[times >= t_f - 1e-12] = p_fol
    # pitch about the mocap y axis; positive pitch turns the tool's forward axis (-x) upward
    quat = Rotation.from_rotvec(np.outer(state[:, 3], [0.0, 1.0, 0.0])).as_quat()
    release_sig = (times >= t_r - 1e-9).astype(np.float64)
    return CartesianPlan(
        times=times,
        positions=state[:, :3],
        orientations=quat,
        release=release_sig,
        target=np.array([-target_distance, 0.0, -target_drop]),
    )

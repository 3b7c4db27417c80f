"""Where a throw lands: drag-free ballistic extrapolation of the release state (paper Eq. 21–25).

The bottle is assumed to leave the hand at the first step where the release signal exceeds 0.5,
with the effector's position and velocity at that step, and then to fly without drag under
gravity (−z) until it crosses the horizontal target plane. Comparing the landing points of a
demonstration and of a rollout gives the throw error.

Positions are relative to the demonstration's motion start (as in the feature vector); the plane
height ``h`` is given in the same frame (``plane_z − origin_z``). All closed form, vectorized.
"""

from __future__ import annotations

import numpy as np

from mimic.features import DT, POS, G

#: Standard gravity, m/s².
GRAVITY = 9.80665


def release_step(g: np.ndarray, threshold: float = 0.5) -> int | None:
    """First step index r with g_r > threshold (Eq. 21), or None if the signal never crosses it."""
    hits = np.flatnonzero(np.asarray(g) > threshold)
    return int(hits[0]) if hits.size else None


def release_state(seq: np.ndarray, threshold: float = 0.5) -> tuple[int, np.ndarray, np.ndarray]:
    """Release step r, position p_r and velocity v_r of a trajectory ``[T, 12]`` (Eq. 21–22).

    The velocity is the backward finite difference v_r = (p_r − p_{r−1}) / Δt, i.e. the difference
    × 100 (the forward difference when r = 0). Raises ValueError if the trajectory never releases
    or has fewer than two steps.
    """
    seq = np.asarray(seq, dtype=np.float64)
    r = release_step(seq[:, G], threshold)
    if r is None:
        raise ValueError("the trajectory never releases")
    if len(seq) < 2:
        raise ValueError("a velocity needs at least two steps")
    pos = seq[:, POS]
    a, b = (r - 1, r) if r > 0 else (0, 1)
    return r, pos[r].copy(), (pos[b] - pos[a]) / DT


def flight_time(
    z0: np.ndarray | float,
    vz: np.ndarray | float,
    plane_z: np.ndarray | float,
    gravity: float = GRAVITY,
) -> np.ndarray:
    """Time until a drag-free projectile at height z0 with vertical speed vz comes down through
    the plane z = plane_z (Eq. 23–24): the later root of z0 + vz·t − ½·g·t² = plane_z,

        t = (vz + sqrt(vz² + 2·g·(z0 − plane_z))) / g.

    NaN where the apex stays below the plane (negative discriminant): such a throw never arrives.
    """
    z0, vz, plane_z = (np.asarray(v, dtype=np.float64) for v in (z0, vz, plane_z))
    disc = vz * vz + 2.0 * gravity * (z0 - plane_z)
    with np.errstate(invalid="ignore"):
        return np.where(disc >= 0.0, (vz + np.sqrt(np.maximum(disc, 0.0))) / gravity, np.nan)


def landing_point(
    position: np.ndarray,
    velocity: np.ndarray,
    plane_z: np.ndarray | float,
    gravity: float = GRAVITY,
) -> np.ndarray:
    """Point ``[..., 3]`` where a projectile released at ``position`` with ``velocity`` (both
    ``[..., 3]``) crosses the plane z = plane_z coming down (Eq. 25): p_xy + v_xy·t, z = plane_z,
    with t from ``flight_time``. NaN where the throw never reaches the plane."""
    position = np.asarray(position, dtype=np.float64)
    velocity = np.asarray(velocity, dtype=np.float64)
    t = flight_time(position[..., 2], velocity[..., 2], plane_z, gravity)
    xy = position[..., :2] + velocity[..., :2] * t[..., None]
    z = np.broadcast_to(np.asarray(plane_z, dtype=np.float64), t.shape) + 0.0 * t
    return np.concatenate([xy, z[..., None]], axis=-1)


def trajectory_landing(
    seq: np.ndarray, plane_z: float, gravity: float = GRAVITY, threshold: float = 0.5
) -> tuple[int | None, np.ndarray]:
    """Release step and landing point of a trajectory ``[T, 12]`` on the plane z = plane_z.

    Returns ``(None, [nan, nan, nan])`` for a trajectory that never releases; the landing point is
    NaN too when the release state never reaches the plane.
    """
    try:
        r, p, v = release_state(seq, threshold)
    except ValueError:
        return None, np.full(3, np.nan)
    return r, landing_point(p, v, plane_z, gravity)


def throw_error(
    demo: np.ndarray, rollout: np.ndarray, plane_z: float, gravity: float = GRAVITY
) -> float:
    """Distance (m) between the demo's and the rollout's landing points on the target plane.

    ``inf`` when the rollout never releases or its throw never reaches the plane (it cannot hit
    the bin); NaN when the demonstration itself has no valid landing point.
    """
    _, a = trajectory_landing(demo, plane_z, gravity)
    if not np.all(np.isfinite(a)):
        return float("nan")
    _, b = trajectory_landing(rollout, plane_z, gravity)
    if not np.all(np.isfinite(b)):
        return float("inf")
    return float(np.linalg.norm(a - b))

"""Where a throw lands, two ways: the paper's drag-free extrapolation (Eq. 21–25) and a robust one.

**Paper (``release_state``, ``trajectory_landing``, ``throw_error``).** The bottle leaves the hand
at the first step r where the release signal exceeds the threshold
(``mimic.features.release_index``, 0.5 by default), with the effector's position p_r and the
one-step backward difference v_r = (p_r − p_{r−1}) / Δt, and flies without drag until it crosses the
horizontal target plane. Kept exactly as the paper defines it, for comparison. Its sensitivity: a
position error ε per sample becomes up to ε·√2·100 m/s of velocity (1 mm of mocap noise → 0.14 m/s),
and a landing moves by about the flight time (0.5–0.8 s) times the velocity error, so millimetres of
noise or a 1–2 ms stamp jitter at 2–3 m/s give decimetres of landing error; it also flies the tool
marker, not the bottle, and ignores drag (an empty bottle lands decimetres short of a parabola).

**Robust (``robust_release_state``, ``drag_landing``, ``robust_landing``).** One estimator for
demonstrations and rollouts alike:

1. the release instant is where the release signal crosses the threshold, linearly interpolated
   between steps r−1 and r (r − 0.5 for a 0/1 demonstration signal: the true release lies
   anywhere in that step);
2. the point followed is the bottle's: b = p + R(q)·o with o the object's position in the
   effector frame while held (``object_offset`` of ``dataset.json``, measured by pre-processing),
   R(q) the step's orientation;
3. the tool's position p and velocity at the release instant come from a local fit over the steps
   ``r − RELEASE_WINDOW[0] .. r + RELEASE_WINDOW[1]`` (a Savitzky–Golay-like estimate evaluated at
   the release instant instead of a grid step) of a piecewise polynomial with a knot at the
   release instant: position and velocity shared by both sides, the powers 2..``RELEASE_FIT_DEGREE``
   free on each side (``release_design``). Why: releasing is where the arm stops pushing and
   starts braking, so the hand's acceleration changes there while its velocity does not; one
   polynomial across that kink bends its slope toward the mean of the two sides. The fit is
   robust (``robust_lstsq``: samples centimetres off the motion, e.g. a tracker that stalled and
   jumped, lose their weight);
4. the held offset R(q)·o at the release instant, and the velocity ω × R·o it adds, from a second
   fit of the same window (value shared, powers 1..``ROTATION_FIT_DEGREE`` free on each side):
   the rate is the one the tool carries from the release on (its steps at and after the
   instant). On a smooth motion the two sides' rates agree; where the tool's turning stops at the
   release (the independent generator, whose bottle leaves with the tool's translational velocity),
   the rate before it would add ω × R·o the bottle never had (0.3 m/s, 5–10 cm of landing);
5. the flight is ``a = −g e_z − k|v|v`` (the session's drag, k from pre-processing), integrated with
   the RK4 of :mod:`mimic.flight` (pre-processing's) and cut at the descending plane crossing
   on its cubic Hermite (:func:`mimic.flight.fly_to_plane`).

Where the window is cut short by the trajectory's ends so that a side keeps too few steps for
its own powers, that fit falls back to one polynomial over the window (degree lowered when fewer
than ``degree + 2`` steps remain).

Positions are relative to the demonstration's motion start (as in the feature vector); the plane
height ``h`` is given in the same frame (``plane_z − origin_z``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.features import DT, POS, QUAT, RELEASE_THRESHOLD, G, release_index
from mimic.flight import fly_to_plane
from mimic.physics import GRAVITY


def step_seconds(seq: np.ndarray) -> float:
    """The step Δt of a feature trajectory, from its time signal (column t advances 1/rate_hz
    per step, at the dataset's rate); ``features.DT`` when there is no usable time column."""
    if len(seq) > 1:
        dt = float(seq[1, 0] - seq[0, 0])
        if 1e-4 < dt < 1.0:
            return dt
    return DT


def release_state(
    seq: np.ndarray, threshold: float = RELEASE_THRESHOLD
) -> tuple[int, np.ndarray, np.ndarray]:
    """Release step r, position p_r and velocity v_r of a trajectory ``[T, 12]`` (Eq. 21–22).

    The velocity is the backward finite difference v_r = (p_r − p_{r−1}) / Δt, i.e. the difference
    × 100 (the forward difference when r = 0). Raises ValueError if the trajectory never releases
    or has fewer than two steps.
    """
    seq = np.asarray(seq, dtype=np.float64)
    r = release_index(seq[:, G], threshold)
    if r is None:
        raise ValueError("the trajectory never releases")
    if len(seq) < 2:
        raise ValueError("a velocity needs at least two steps")
    pos = seq[:, POS]
    a, b = (r - 1, r) if r > 0 else (0, 1)
    return r, pos[r].copy(), (pos[b] - pos[a]) / step_seconds(seq)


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
    seq: np.ndarray, plane_z: float, gravity: float = GRAVITY, threshold: float = RELEASE_THRESHOLD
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
    demo: np.ndarray,
    rollout: np.ndarray,
    plane_z: float,
    gravity: float = GRAVITY,
    threshold: float = RELEASE_THRESHOLD,
) -> float:
    """Distance (m) between the demo's and the rollout's landing points on the target plane.

    ``inf`` when the rollout never releases or its throw never reaches the plane (it cannot hit
    the bin); NaN when the demonstration itself has no valid landing point.
    """
    _, a = trajectory_landing(demo, plane_z, gravity, threshold)
    if not np.all(np.isfinite(a)):
        return float("nan")
    _, b = trajectory_landing(rollout, plane_z, gravity, threshold)
    if not np.all(np.isfinite(b)):
        return float("inf")
    return float(np.linalg.norm(a - b))


# ------------------------------------------------------------------------------- robust

#: Degree of the local piecewise polynomial of the tool's position (both sides of the release).
RELEASE_FIT_DEGREE = 3
#: Steps fitted before and after the release step r (r itself included): 21 steps, 210 ms.
RELEASE_WINDOW: tuple[int, int] = (10, 10)
#: Degree of each side's polynomial of the held offset R(q)·o (its rate: ω × R·o).
ROTATION_FIT_DEGREE = 1
#: RK4 step of the robust flight (s) and the longest flight followed (s), as pre-processing.
FLIGHT_STEP_S = 0.01
MAX_FLIGHT_S = 3.0
#: Robust fit of the release window: residual scale floor (m) and reweighting iterations.
ROBUST_SCALE_FLOOR_M = 0.002
ROBUST_ITERATIONS = 5
#: Longest run of consecutive bad samples the robust fit's start can leave out.
ROBUST_MAX_BLOCK = 4


@dataclass(frozen=True)
class ReleaseState:
    """Robust release state of one trajectory: the release step r (first g > threshold), the
    release instant in (fractional) steps, and the bottle's position and velocity there (m, m/s)."""

    step: int
    instant: float
    position: np.ndarray
    velocity: np.ndarray


def release_instant(g: np.ndarray, threshold: float = RELEASE_THRESHOLD) -> float | None:
    """Fractional step where the release signal first crosses ``threshold``: linear interpolation
    between steps r − 1 and r (r − 0.5 for a 0/1 signal; r when r = 0); None if it never does."""
    g = np.asarray(g, dtype=np.float64)
    r = release_index(g, threshold)
    if r is None:
        return None
    if r == 0:
        return 0.0
    lo, hi = g[r - 1], g[r]
    frac = (threshold - lo) / (hi - lo) if hi > lo else 1.0
    return float(r - 1 + np.clip(frac, 0.0, 1.0))


def object_points(seq: np.ndarray, object_offset: np.ndarray | None) -> np.ndarray:
    """Positions [T, 3] of the held object: p + R(q)·o for each step (the effector's position when
    ``object_offset`` is None). Quaternions are normalized first (rollouts need not be unit)."""
    seq = np.asarray(seq, dtype=np.float64)
    pos = seq[:, POS]
    if object_offset is None:
        return pos.copy()
    q = seq[:, QUAT]
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return pos + Rotation.from_quat(q).apply(np.asarray(object_offset, dtype=np.float64))


def robust_release_state(
    seq: np.ndarray,
    object_offset: np.ndarray | None = None,
    *,
    window: tuple[int, int] = RELEASE_WINDOW,
    degree: int = RELEASE_FIT_DEGREE,
    threshold: float = RELEASE_THRESHOLD,
    instant: float | None = None,
    robust: bool = True,
    knot: bool = True,
    rotation_degree: int = ROTATION_FIT_DEGREE,
) -> ReleaseState:
    """Robust release state of a trajectory ``[T, 12]`` (see the module docstring, steps 1–4).

    ``instant`` (fractional steps) overrides the release instant found from the signal (e.g. a
    release time known from elsewhere); the window stays around the step r = ceil(instant) then.
    ``robust=False`` fits plain least squares instead of ``robust_lstsq``; ``knot=False`` fits one
    polynomial of ``degree`` across the release to the bottle's point (the estimator before the
    knot, for comparison). The window is cut at the trajectory's ends. Raises ValueError if the
    trajectory never releases or has fewer than two steps.
    """
    seq = np.asarray(seq, dtype=np.float64)
    if instant is None:
        r = release_index(seq[:, G], threshold)
        if r is None:
            raise ValueError("the trajectory never releases")
        s0 = release_instant(seq[:, G], threshold)
        assert s0 is not None
    else:
        s0 = float(instant)
        r = int(np.clip(np.ceil(s0 - 1e-9), 0, len(seq) - 1))
    if len(seq) < 2:
        raise ValueError("a velocity needs at least two steps")
    lo, hi = max(0, r - window[0]), min(len(seq), r + window[1] + 1)
    if hi - lo < 2:  # a one-step window (window (0, 0)): widen to two steps
        lo, hi = (r - 1, r + 1) if r > 0 else (0, 2)
    dt = step_seconds(seq)
    s = np.arange(lo, hi) - s0
    fit = robust_lstsq if robust else _lstsq
    if not knot:
        pts = object_points(seq[lo:hi], object_offset)
        deg = int(min(degree, max(1, hi - lo - 2)))
        c = fit(release_design(s, deg, deg), pts)
        return ReleaseState(r, s0, c[0].copy(), c[1] / dt)
    tool = seq[lo:hi, POS]
    c = fit(release_design(s, *_knot_degrees(s, degree, smooth=1)), tool)
    position, velocity = c[0].copy(), c[1] / dt
    if object_offset is not None:
        u0, w = _held_offset(
            seq[lo:hi], s, np.asarray(object_offset, dtype=np.float64), rotation_degree, fit
        )
        position = position + u0
        velocity = velocity + np.cross(w / dt, u0)
    return ReleaseState(r, s0, position, velocity)


def _held_offset(
    seq: np.ndarray, s: np.ndarray, offset: np.ndarray, degree: int, fit: Any
) -> tuple[np.ndarray, np.ndarray]:
    """The held offset R·o at the knot (s = 0) and the tool's rotation rate there (rad per step,
    world frame) from the steps at and after it: the rotation vectors of R(q_i)·R_ref⁻¹ (R_ref the
    orientation of the step nearest the knot) fitted with ``release_design`` (value shared, powers
    1..``degree`` free on each side; one polynomial where a side is too short). A turn at a
    constant rate is then exact (its rotation vectors are linear in time)."""
    q = seq[:, QUAT] / np.linalg.norm(seq[:, QUAT], axis=1, keepdims=True)
    rot = Rotation.from_quat(q)
    ref = rot[int(np.argmin(np.abs(s)))]
    vec = (rot * ref.inv()).as_rotvec()
    deg, smooth = _knot_degrees(s, degree, smooth=0)
    c = fit(release_design(s, deg, smooth), vec)
    rate = c[2] if smooth < deg else c[1]  # the s >= 0 side's slope (the shared one, no knot)
    r0 = Rotation.from_rotvec(c[0]) * ref
    return r0.apply(offset), rate


def _knot_degrees(s: np.ndarray, degree: int, smooth: int) -> tuple[int, int]:
    """(degree, smooth) of ``release_design`` for the samples at ``s``: the knot where each side
    has at least ``degree − smooth + 1`` samples, else one polynomial (smooth = degree) of a degree
    the window can carry (at most n − 2)."""
    left, right = int(np.count_nonzero(s < 0)), int(np.count_nonzero(s >= 0))
    if degree > smooth and min(left, right) >= degree - smooth + 1:
        return degree, smooth
    deg = int(min(degree, max(1, len(s) - 2)))
    return deg, deg


def release_design(s: np.ndarray, degree: int, smooth: int) -> np.ndarray:
    """Design matrix [n, smooth + 1 + 2·(degree − smooth)] of a piecewise polynomial in ``s`` with a
    knot at s = 0: the powers 0..``smooth`` shared by both sides (its value and first ``smooth``
    derivatives continuous there), each higher power up to ``degree`` once for s < 0 and once
    for s ≥ 0 (in that order). ``smooth = degree``: one polynomial (increasing powers). The
    coefficients of s⁰ and s¹ are the value and slope at the knot (the slope from the s ≥ 0 side
    is the column after the s < 0 one when ``smooth`` is 0)."""
    s = np.asarray(s, dtype=np.float64)
    cols = [s**j for j in range(smooth + 1)]
    left = s < 0
    for j in range(smooth + 1, degree + 1):
        cols += [np.where(left, s**j, 0.0), np.where(left, 0.0, s**j)]
    return np.stack(cols, axis=1)


def _lstsq(design: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.linalg.lstsq(design, points, rcond=None)[0]


def robust_polyfit(
    s: np.ndarray,
    points: np.ndarray,
    degree: int,
    *,
    scale_floor: float = ROBUST_SCALE_FLOOR_M,
    iterations: int = ROBUST_ITERATIONS,
    max_block: int = ROBUST_MAX_BLOCK,
) -> np.ndarray:
    """``robust_lstsq`` of one polynomial of ``degree`` in ``s``: ``[degree + 1, 3]``, highest
    power first (``numpy.polyfit`` order)."""
    coef = robust_lstsq(
        np.vander(np.asarray(s, dtype=np.float64), degree + 1),
        points,
        scale_floor=scale_floor,
        iterations=iterations,
        max_block=max_block,
    )
    return coef


def robust_lstsq(
    design: np.ndarray,
    points: np.ndarray,
    *,
    scale_floor: float = ROBUST_SCALE_FLOOR_M,
    iterations: int = ROBUST_ITERATIONS,
    max_block: int = ROBUST_MAX_BLOCK,
) -> np.ndarray:
    """Least-squares coefficients [m, 3] of ``design`` [n, m] fitted to ``points`` [n, 3] (all
    three axes with one weight per sample), robust to a short run of bad samples.

    Why: with arrival-time stamps a tracker's samples can stall for a few steps and then jump to
    catch up (a burst delivered late); those samples are centimetres off the motion and a plain
    least-squares fit bends toward them. Start: of the least-squares fits that leave out no
    block, or one block of up to ``max_block`` consecutive samples (keeping at least twice as
    many samples as coefficients), the one with the smallest median residual distance (least
    median, over all samples). Then, repeatedly, least squares over the samples whose residual
    distance is under c = 4.685 × max(1.4826 × median residual, ``scale_floor``) (a
    hard-rejection, "skipped" fit) until that set stops changing. Clean data (noise and model
    misfit well under the floor) keeps every sample, so the result is then exactly the ordinary
    least-squares fit.
    """
    design = np.asarray(design, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    n, m = design.shape

    def residual(c: np.ndarray) -> np.ndarray:
        return np.linalg.norm(design @ c - points, axis=1)

    coef = _lstsq(design, points)
    best = float(np.median(residual(coef)))
    # a left-out block keeps at least twice as many samples as coefficients
    for length in range(1, max(0, min(max_block, n - 2 * m)) + 1):
        for start in range(n - length + 1):
            keep = np.r_[0:start, start + length : n]
            c = _lstsq(design[keep], points[keep])
            score = float(np.median(residual(c)))
            if score < best - 1e-12:
                coef, best = c, score
    inliers = None
    for _ in range(iterations):
        res = residual(coef)
        keep = res < 4.685 * max(1.4826 * float(np.median(res)), scale_floor)
        if np.count_nonzero(keep) < m + 1:
            break
        if inliers is not None and np.array_equal(keep, inliers):
            break
        inliers = keep
        coef = _lstsq(design[keep], points[keep])
    return coef


def drag_landing(
    position: np.ndarray,
    velocity: np.ndarray,
    plane_z: np.ndarray | float,
    drag_k: np.ndarray | float = 0.0,
    gravity: float = GRAVITY,
    *,
    step: float = FLIGHT_STEP_S,
    max_time: float = MAX_FLIGHT_S,
) -> np.ndarray:
    """Where flights from ``position``/``velocity`` ([B, 3] or [3]) under ``a = −g e_z − k|v|v``
    first cross the plane z = plane_z going down: [B, 3] (or [3]), NaN where none does within
    ``max_time``. RK4 of :mod:`mimic.flight` (``fly_to_plane``), crossing on its cubic Hermite; with
    k = 0 both are exact for the parabola (to rounding)."""
    p = np.asarray(position, dtype=np.float64)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    v = np.atleast_2d(np.asarray(velocity, dtype=np.float64))
    n = len(p)
    plane = np.broadcast_to(np.asarray(plane_z, dtype=np.float64), (n,))
    k = np.broadcast_to(np.asarray(drag_k, dtype=np.float64), (n,))
    pts, _ = fly_to_plane(
        np.hstack([p, v]), k, plane, gravity, step, max_time, chunk=int(np.ceil(max_time / step))
    )
    out = pts
    return out[0] if single else out


def robust_landing(
    seq: np.ndarray,
    plane_z: float,
    drag_k: float = 0.0,
    object_offset: np.ndarray | None = None,
    gravity: float = GRAVITY,
    *,
    window: tuple[int, int] = RELEASE_WINDOW,
    degree: int = RELEASE_FIT_DEGREE,
    threshold: float = RELEASE_THRESHOLD,
) -> tuple[ReleaseState | None, np.ndarray]:
    """Robust release state and landing point of a trajectory ``[T, 12]`` on z = plane_z.

    Returns ``(None, [nan, nan, nan])`` for a trajectory that never releases; the landing point is
    NaN too when the flight never comes down through the plane.
    """
    try:
        st = robust_release_state(
            seq, object_offset, window=window, degree=degree, threshold=threshold
        )
    except ValueError:
        return None, np.full(3, np.nan)
    return st, drag_landing(st.position, st.velocity, plane_z, drag_k, gravity)

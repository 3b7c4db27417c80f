"""The flight of a thrown object with quadratic air drag, one model for every stage.

The object (a bottle, a ball) flies with ``a = -g e_z - k |v| v`` (k in 1/m, see
:class:`mimic.physics.Bottle`). This module owns that model and everything computed from it:

* integration: :func:`integrate` (batched fixed-step RK4 on a uniform step or on any sequence of
  steps; pre-processing's fits, the planner's shooting and the throw metrics) and
  :func:`solve_flight` (adaptive DOP853 with dense output, ``scipy.integrate.solve_ivp``; the
  mocap simulator's ground truth, an integrator independent of the RK4);
* the plane crossing: :func:`hermite_crossing` (the cubic Hermite of positions and velocities
  inside one step), :func:`fly_to_plane` (batched, forward) and :func:`descend_to_plane` (one
  flight, forward or traced back, with the curve for figures);
* aiming: :func:`drag_free_speed`, :func:`launch_direction`, :func:`required_speed` and
  :func:`release_velocity` (batched RK4 secant shooting, the planner) and
  :func:`solve_release_velocity` (DOP853 shooting, the simulator);
* fitting a flight to samples: :func:`fit_drag_flight` (least squares on the samples' own
  times, uniform or not, with an optional robust loss and an optional pivot offset of a tumbling
  body), :func:`fit_drag_state` (its tuple form), :func:`fit_parabola_coefficients`;
* uncertainty: :func:`target_covariance` / :func:`target_sigma_m` (the standard error of the
  plane crossing), :func:`flight_tail_error_m` (fit the head, predict the tail) and
  :func:`expected_fit_rms_m` (the rms a good fit leaves at a given noise);
* :func:`drag_bounds`, the range of k from a range of terminal speeds.

Positions are metres, times seconds, states ``(p, v)`` of 6 numbers (m, m/s), world z up.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, least_squares, root_scalar
from scipy.spatial.transform import Rotation

from mimic.physics import GRAVITY

#: DOP853 tolerances of :func:`solve_flight` and :func:`solve_release_velocity`.
REFERENCE_RTOL = 1e-10
REFERENCE_ATOL = 1e-11


class NoCrossing(ValueError):
    """A flight never crosses the plane (going down) where it is looked for; ``early``: it does,
    but before the earliest time allowed."""

    def __init__(self, message: str, early: bool = False) -> None:
        super().__init__(message)
        self.early = early


# ------------------------------------------------------------------------------ the model


def acceleration(v: np.ndarray, k: np.ndarray | float, gravity: float = GRAVITY) -> np.ndarray:
    """``-g e_z - k |v| v`` for velocities ``v`` [..., 3] (``k`` broadcast over leading axes)."""
    v = np.asarray(v, dtype=np.float64)
    kk = np.asarray(k, dtype=np.float64)[..., None]
    a = -(kk * np.linalg.norm(v, axis=-1, keepdims=True)) * v
    a[..., 2] -= gravity
    return a


def drag_bounds(terminal_speed_range: tuple[float, float], gravity: float) -> tuple[float, float]:
    """Physical range of k (1/m) from a range of terminal speeds ``v_t = sqrt(g / k)`` (m/s)."""
    lo, hi = terminal_speed_range
    return gravity / hi**2, gravity / lo**2


# ------------------------------------------------------------------------------ integration


def integrate(
    state: np.ndarray, k: np.ndarray, g: float, h: float | np.ndarray, n: int | None = None
) -> np.ndarray:
    """RK4 of the drag flight for a batch: state [B, 6] (p, v), drag coefficients k [B].

    ``h`` is a step (s) taken ``n`` times, or a sequence of steps (``n`` None: one per entry,
    uneven steps allowed). Returns [B, n+1, 6]; negative steps integrate backwards in time."""
    state = np.asarray(state, dtype=np.float64)
    if n is None:
        steps = [float(s) for s in np.asarray(h, dtype=np.float64).ravel()]
    else:
        steps = [float(h)] * int(n)
    out = np.empty((state.shape[0], len(steps) + 1, 6))
    out[:, 0] = state
    p, v = state[:, :3].copy(), state[:, 3:].copy()
    kk = np.asarray(k, dtype=np.float64)[:, None]
    gz = np.array([0.0, 0.0, g])

    def acc(u: np.ndarray) -> np.ndarray:
        return -(kk * np.sqrt(np.einsum("ij,ij->i", u, u))[:, None]) * u - gz

    for i, hh in enumerate(steps):
        half, sixth = 0.5 * hh, hh / 6.0
        a1 = acc(v)
        a2 = acc(v + half * a1)
        a3 = acc(v + half * a2)
        a4 = acc(v + hh * a3)
        p = p + hh * (v + sixth * (a1 + a2 + a3))
        v = v + sixth * (a1 + 2.0 * (a2 + a3) + a4)
        out[:, i + 1, :3] = p
        out[:, i + 1, 3:] = v
    return out


#: The name pre-processing, the planner and the metrics imported it by.
integrate_drag = integrate


def _rhs(k: float, gravity: float) -> Callable[[float, np.ndarray], np.ndarray]:
    def f(_t: float, y: np.ndarray) -> np.ndarray:
        v = y[3:]
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        return np.array(
            [v[0], v[1], v[2], -k * speed * v[0], -k * speed * v[1], -gravity - k * speed * v[2]]
        )

    return f


@dataclass
class ReferenceFlight:
    """A DOP853 flight: ``sol`` maps time since the start to the state [6, N] (scipy
    OdeSolution); ``crossing_time`` and ``crossing`` are the descending crossing of the plane."""

    sol: Callable[[np.ndarray | float], np.ndarray]
    crossing_time: float
    crossing: np.ndarray


def solve_flight(
    p0: np.ndarray,
    v0: np.ndarray,
    k: float,
    plane_z: float = 0.0,
    gravity: float = GRAVITY,
    max_time: float = 10.0,
) -> ReferenceFlight | None:
    """The drag flight from (p0, v0) integrated by ``solve_ivp`` (DOP853, rtol 1e-10) until it
    crosses ``plane_z`` going down, with dense output; None when it does not within
    ``max_time``. Independent of the RK4 of :func:`integrate` (a check on it)."""

    def hit(_t: float, y: np.ndarray) -> float:
        return float(y[2] - plane_z)

    hit.terminal = True  # type: ignore[attr-defined]
    hit.direction = -1  # type: ignore[attr-defined]
    res = solve_ivp(
        _rhs(float(k), gravity),
        (0.0, max_time),
        np.concatenate([np.asarray(p0, dtype=np.float64), np.asarray(v0, dtype=np.float64)]),
        method="DOP853",
        rtol=REFERENCE_RTOL,
        atol=REFERENCE_ATOL,
        events=hit,
        dense_output=True,
    )
    if not res.success or len(res.t_events[0]) == 0:
        return None
    crossing = np.asarray(res.y_events[0][0][:3], dtype=np.float64)
    crossing[2] = plane_z
    return ReferenceFlight(res.sol, float(res.t_events[0][0]), crossing)


# ------------------------------------------------------------------------------ crossing


def hermite_positions(s0: np.ndarray, s1: np.ndarray, h: float, s: np.ndarray) -> np.ndarray:
    """Cubic Hermite of positions and velocities between states ``s0`` and ``s1`` [..., 6]
    (``h`` apart) at step fractions ``s`` [m]: [..., m, 3]."""
    s = np.asarray(s, dtype=np.float64)[:, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    s0, s1 = np.asarray(s0)[..., None, :], np.asarray(s1)[..., None, :]
    return h00 * s0[..., :3] + h10 * h * s0[..., 3:] + h01 * s1[..., :3] + h11 * h * s1[..., 3:]


def hermite_crossing(
    s0: np.ndarray, s1: np.ndarray, h: float, plane_z: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Where the cubic Hermite between states ``s0`` and ``s1`` [6] or [B, 6] (``h`` apart)
    first descends through ``plane_z``: the step fraction ([] or [B]) and the position ([3] or
    [B, 3]); 401 points, linear between the two around the crossing."""
    s = np.linspace(0.0, 1.0, 401)
    p = hermite_positions(s0, s1, h, s)  # [..., 401, 3]
    pl = np.asarray(plane_z, dtype=np.float64)[..., None]
    j = np.maximum(np.argmax(p[..., 2] < pl, axis=-1), 1)[..., None]
    a = np.take_along_axis(p, (j - 1)[..., None], axis=-2)[..., 0, :]
    b = np.take_along_axis(p, j[..., None], axis=-2)[..., 0, :]
    w = (a[..., 2] - pl[..., 0]) / (a[..., 2] - b[..., 2])
    frac = s[j[..., 0] - 1] + w * (s[1] - s[0])
    return frac, a + w[..., None] * (b - a)


def _hermite_crossing(
    s0: np.ndarray, s1: np.ndarray, h: float, plane_z: float
) -> tuple[float, np.ndarray]:
    """One-flight :func:`hermite_crossing` (the name pre-processing and the metrics used)."""
    frac, point = hermite_crossing(s0, s1, h, plane_z)
    return float(frac), point


def fly_to_plane(
    state: np.ndarray,
    k: float | np.ndarray,
    plane_z: float | np.ndarray,
    gravity: float = GRAVITY,
    h: float = 0.002,
    max_time: float = 6.0,
    chunk: int = 25,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate flights ``state`` [B, 6] (p, v) until each first crosses ``z = plane_z`` going
    down (``k`` and ``plane_z`` scalars or [B]). Returns the crossing points [B, 3] and times [B]
    (NaN where there is no crossing within ``max_time``, or an input is not finite). RK4 of
    step ``h`` in chunks of ``chunk`` steps; the crossing on the cubic Hermite of the step."""
    state = np.atleast_2d(np.asarray(state, dtype=np.float64))
    n = len(state)
    kk = np.broadcast_to(np.asarray(k, dtype=np.float64), (n,)).copy()
    plane = np.broadcast_to(np.asarray(plane_z, dtype=np.float64), (n,)).copy()
    point = np.full((n, 3), np.nan)
    when = np.full(n, np.nan)
    alive = np.flatnonzero(np.isfinite(state).all(1) & np.isfinite(kk) & np.isfinite(plane))
    cur = state.copy()
    t0 = 0.0
    while len(alive) and t0 < max_time - 1e-12:
        traj = integrate(cur[alive], kk[alive], gravity, h, chunk)  # [b, chunk+1, 6]
        z = traj[:, :, 2] - plane[alive, None]
        cross = (z[:, :-1] >= 0) & (z[:, 1:] < 0)
        hit = cross.any(axis=1)
        if hit.any():
            rows = np.flatnonzero(hit)
            i = np.argmax(cross[rows], axis=1)
            frac, pts = hermite_crossing(traj[rows, i], traj[rows, i + 1], h, plane[alive[rows]])
            pts[:, 2] = plane[alive[rows]]
            point[alive[rows]] = pts
            when[alive[rows]] = t0 + (i + frac) * h
        # flights already below the plane and falling never come back up
        dead = hit | ((z[:, -1] < 0) & (traj[:, -1, 5] < 0))
        cur[alive] = traj[:, -1]
        alive = alive[~dead]
        t0 += chunk * h
    return point, when


@dataclass
class PlaneCrossing:
    """Where one flight crosses the plane going down: ``time`` (s from the state's time, negative
    when traced back), ``point`` [3], and the curve [n] / [n, 3] from the state to the crossing."""

    time: float
    point: np.ndarray
    curve_t: np.ndarray
    curve_p: np.ndarray


def descend_to_plane(
    state: np.ndarray,
    k: float,
    plane_z: float,
    gravity: float = GRAVITY,
    *,
    h: float = 0.01,
    max_time: float = 3.0,
    t_min: float = -np.inf,
) -> PlaneCrossing:
    """The descending crossing of ``plane_z`` by the flight through ``state`` [6]: integrated
    on (RK4 of ``h``, chunks of 20 steps, up to ``max_time``) when the state is at or above the
    plane, else traced back to ``t_min`` (the last crossing before the state). Raises
    :class:`NoCrossing` when there is none, or it lies before ``t_min``."""
    hit = _descend(np.asarray(state, dtype=np.float64)[None], np.array([float(k)]), plane_z,
                   gravity, h, max_time, t_min, curves=True)[0]  # fmt: skip
    assert hit is not None  # strict: no crossing raised
    return hit


def plane_crossings(
    states: np.ndarray,
    k: np.ndarray,
    plane_z: float,
    gravity: float = GRAVITY,
    *,
    h: float = 0.01,
    max_time: float = 3.0,
    t_min: float = -np.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`descend_to_plane` for a batch [B, 6] with k [B]: times [B] and points [B, 3],
    NaN where there is no crossing."""
    res = _descend(np.atleast_2d(np.asarray(states, dtype=np.float64)),
                   np.asarray(k, dtype=np.float64), plane_z, gravity, h, max_time, t_min,
                   curves=False, strict=False)  # fmt: skip
    times = np.array([np.nan if r is None else r.time for r in res])
    points = np.array([np.full(3, np.nan) if r is None else r.point for r in res])
    return times, points


def _descend(
    st: np.ndarray,
    k: np.ndarray,
    plane_z: float,
    gravity: float,
    hs: float,
    max_time: float,
    t_min: float,
    *,
    curves: bool,
    strict: bool = True,
) -> list[PlaneCrossing | None]:
    out: list[PlaneCrossing | None] = [None] * len(st)
    fwd = np.flatnonzero(st[:, 2] >= plane_z)
    back = np.flatnonzero(st[:, 2] < plane_z)
    groups: list[tuple[np.ndarray, np.ndarray, float]] = []
    if len(fwd):
        chunks = [st[fwd][:, None, :]]
        cur, t_done = st[fwd], 0.0
        while t_done < max_time:
            part = integrate(cur, k[fwd], gravity, hs, 20)
            chunks.append(part[:, 1:])
            cur, t_done = part[:, -1], t_done + 20 * hs
            if np.all((part[:, -1, 2] < plane_z) & (part[:, -1, 5] < 0)):
                break
        traj = np.concatenate(chunks, axis=1)
        groups.append((fwd, traj, 1.0))
    if len(back):
        m = int(np.ceil(max(0.0, -t_min if np.isfinite(t_min) else 0.0) / hs))
        if m:
            traj = integrate(st[back], k[back], gravity, -hs, m)[:, ::-1]
        else:
            traj = st[back][:, None, :]
        groups.append((back, traj, -1.0))
    for rows, traj, sign in groups:
        n = traj.shape[1]
        t_axis = np.arange(n) * hs if sign > 0 else (np.arange(n) - (n - 1)) * hs
        for r, row in enumerate(rows):
            tr = traj[r]
            z = tr[:, 2]
            down = np.flatnonzero((z[:-1] >= plane_z) & (z[1:] < plane_z) & (tr[:-1, 5] < 0))
            if not len(down):
                if strict:
                    raise NoCrossing(
                        f"the fitted flight does not descend through z = {plane_z} m "
                        f"(lowest {z.min():.3f} m, highest {z.max():.3f} m)"
                    )
                continue
            i = int(down[0]) if sign > 0 else int(down[-1])
            frac, hit = _hermite_crossing(tr[i], tr[i + 1], hs, plane_z)
            t_hit = float(t_axis[i] + frac * hs)
            if t_hit < t_min:
                if strict:
                    raise NoCrossing("the flight crosses the plane before t_min", early=True)
                continue
            point = np.array([hit[0], hit[1], plane_z])
            if curves:
                keep = t_axis <= t_hit
                ct, cp = np.append(t_axis[keep], t_hit), np.vstack([tr[keep, :3], point])
            else:
                ct, cp = np.array([t_hit]), point[None]
            out[row] = PlaneCrossing(t_hit, point, ct, cp)
    return out


# ------------------------------------------------------------------------------ aiming


def drag_free_speed(
    distance: np.ndarray | float,
    drop: np.ndarray | float,
    elevation: np.ndarray | float,
    gravity: float = GRAVITY,
) -> np.ndarray:
    """Speed of the drag-free parabola covering ``distance`` while falling ``drop`` at launch
    ``elevation`` (rad); NaN where no speed does."""
    distance, drop, elevation = (
        np.asarray(a, dtype=np.float64) for a in (distance, drop, elevation)
    )
    c, t = np.cos(elevation), np.tan(elevation)
    denom = 2.0 * c * c * (distance * t + drop)
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = np.sqrt(gravity * distance**2 / np.maximum(denom, 1e-300))
    return np.where(denom > 0, speed, np.nan)


def launch_direction(p0: np.ndarray, target: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Unit launch directions [B, 3] toward ``target`` (azimuth) at ``elevation`` (rad)."""
    p0 = np.atleast_2d(p0)
    d = np.asarray(target, dtype=np.float64)[:2] - p0[:, :2]
    az = np.arctan2(d[:, 1], d[:, 0])
    e = np.asarray(elevation, dtype=np.float64)
    return np.column_stack([np.cos(e) * np.cos(az), np.cos(e) * np.sin(az), np.sin(e)])


def required_speed(
    p0: np.ndarray,
    target: np.ndarray,
    elevation: np.ndarray,
    k: float,
    gravity: float = GRAVITY,
    h: float = 0.004,
    tol: float = 1e-5,
    max_speed: float = 25.0,
    iterations: int = 14,
) -> np.ndarray:
    """Launch speeds [B] from ``p0`` [B, 3] at ``elevation`` [B] (rad) whose drag flight (RK4 of
    ``h``) crosses the plane ``z = target[2]`` at the target's horizontal position, by batched
    secant shooting on the range from the drag-free speed (a drag flight without wind stays in
    its vertical launch plane, so the azimuth is the target's). NaN: not within ``max_speed``
    m/s, or the target is not below the release point."""
    p0 = np.atleast_2d(np.asarray(p0, dtype=np.float64))
    target = np.asarray(target, dtype=np.float64)
    e = np.broadcast_to(np.asarray(elevation, dtype=np.float64), (len(p0),)).copy()
    dist = np.hypot(*(target[:2] - p0[:, :2]).T)
    drop = p0[:, 2] - target[2]
    u = launch_direction(p0, target, e)
    az = u[:, :2] / np.maximum(np.linalg.norm(u[:, :2], axis=1, keepdims=True), 1e-12)

    def range_at(speed: np.ndarray, rows: np.ndarray) -> np.ndarray:
        state = np.column_stack([p0[rows], speed[:, None] * u[rows]])
        pts, _ = fly_to_plane(state, k, float(target[2]), gravity, h)
        return np.einsum("ij,ij->i", pts[:, :2] - p0[rows, :2], az[rows])

    s0 = drag_free_speed(dist, drop, e, gravity) * (1.0 + (0.1 if k > 0 else 0.0))
    out = np.full(len(p0), np.nan)
    rows = np.flatnonzero(np.isfinite(s0) & (drop > 0) & (s0 < max_speed))
    if not len(rows):
        return out
    sa, sb = s0[rows], s0[rows] * 1.1
    fa = range_at(sa, rows) - dist[rows]
    fb = range_at(sb, rows) - dist[rows]
    for _ in range(iterations):
        ok = np.isfinite(fa) & np.isfinite(fb)
        done = np.abs(fb) < tol
        slope = np.where(ok & (np.abs(fb - fa) > 1e-14), (fb - fa) / (sb - sa), np.nan)
        step = np.where(np.isfinite(slope) & (slope > 0), -fb / slope, 0.0)
        sn = np.where(done | ~np.isfinite(slope), sb, np.clip(sb + step, 0.5 * sb, 2.0 * sb))
        todo = ~done & np.isfinite(slope)
        if not todo.any():
            break
        fn = fb.copy()
        fn[todo] = range_at(sn[todo], rows[todo]) - dist[rows[todo]]
        sa, fa = np.where(todo, sb, sa), np.where(todo, fb, fa)
        sb, fb = np.where(todo, sn, sb), fn
    good = np.isfinite(fb) & (np.abs(fb) < 10 * tol) & (sb < max_speed)
    out[rows[good]] = sb[good]
    return out


def release_velocity(
    p0: np.ndarray,
    target: np.ndarray,
    elevation: float,
    k: float,
    gravity: float = GRAVITY,
    h: float = 0.0004,
) -> np.ndarray | None:
    """The release velocity [3] from ``p0`` at ``elevation`` (rad) that lands on ``target``
    (RK4 shooting of :func:`required_speed` on a fine step); None when there is none."""
    s = required_speed(np.asarray(p0)[None], target, np.array([elevation]), k, gravity, h, 1e-7)
    if not np.isfinite(s[0]):
        return None
    return s[0] * launch_direction(np.asarray(p0)[None], target, np.array([elevation]))[0]


def _range_2d(speed: float, elevation: float, drop: float, k: float, gravity: float) -> float:
    """Horizontal distance a DOP853 flight covers until it has fallen ``drop`` below release."""
    c, s = math.cos(elevation), math.sin(elevation)

    def f(_t: float, y: np.ndarray) -> np.ndarray:
        sp = math.hypot(y[2], y[3])
        return np.array([y[2], y[3], -k * sp * y[2], -gravity - k * sp * y[3]])

    def hit(_t: float, y: np.ndarray) -> float:
        return float(y[1] + drop)

    hit.terminal = True  # type: ignore[attr-defined]
    hit.direction = -1  # type: ignore[attr-defined]
    res = solve_ivp(
        f,
        (0.0, 20.0),
        np.array([0.0, 0.0, speed * c, speed * s]),
        method="DOP853",
        rtol=REFERENCE_RTOL,
        atol=REFERENCE_ATOL,
        events=hit,
    )
    if len(res.t_events[0]) == 0:
        return math.inf
    return float(res.y_events[0][0][0])


def solve_release_velocity(
    p0: np.ndarray,
    target: np.ndarray,
    elevation: float,
    k: float,
    plane_z: float = 0.0,
    gravity: float = GRAVITY,
) -> np.ndarray:
    """Release velocity [3] at launch ``elevation`` (rad) whose flight from ``p0`` crosses
    ``z = plane_z`` at ``target`` (x, y): secant shooting on the speed over DOP853 flights,
    brentq on a bracket where the secant does not converge (the simulator's aim; independent
    of the RK4 of :func:`release_velocity`). Raises ValueError when none reaches the target."""
    p0 = np.asarray(p0, dtype=np.float64)
    d = np.asarray(target[:2], dtype=np.float64) - p0[:2]
    distance = float(np.hypot(*d))
    drop = float(p0[2] - plane_z)
    if distance <= 0 or drop <= 0:
        raise ValueError("target must lie away from and below the release point")
    s_free = float(drag_free_speed(distance, drop, elevation, gravity))
    if not np.isfinite(s_free):
        raise ValueError(f"elevation {math.degrees(elevation):.1f} deg cannot reach the target")
    if k <= 0:
        speed = s_free
    else:

        def miss(s: float) -> float:
            return _range_2d(s, elevation, drop, k, gravity) - distance

        res = root_scalar(
            miss,
            method="secant",
            x0=s_free * 1.05,
            x1=s_free * 1.15,
            xtol=1e-11,
            rtol=1e-13,
            maxiter=30,
        )
        if res.converged and res.root > s_free:
            speed = float(res.root)
        else:
            lo, hi = s_free, s_free * 1.6
            while miss(hi) < 0:
                lo, hi = hi, hi * 1.6
                if hi > 200:
                    raise ValueError("no release speed reaches the target")
            speed = float(brentq(miss, lo, hi, xtol=1e-12, rtol=1e-13))
    u = d / distance
    return np.array(
        [
            speed * math.cos(elevation) * u[0],
            speed * math.cos(elevation) * u[1],
            speed * math.sin(elevation),
        ]
    )


# ------------------------------------------------------------------------------ fitting


@dataclass
class DragFit:
    """A drag flight fitted to samples (see :func:`fit_drag_flight`).

    ``state`` (p, v) [6] of the centre of mass at time 0 of the samples' clock (``t[0]`` unless
    ``t0`` was given); ``k`` (1/m), fitted or given; ``k_std`` its standard error (inf when k is
    fixed, ends on a bound or is not identified); ``offset`` [3] the pivot offset in the body
    frame (None without orientations); ``rms`` the RMS residual distance (m); ``residuals`` [n,
    3]; ``cov`` the covariance of ``params`` (Gauss-Newton, scaled by the residual variance;
    NaN where singular); ``jac_k`` the residuals' derivative with respect to k [3n] (for a
    given k's uncertainty); ``names`` the parameters in order."""

    state: np.ndarray
    k: float
    k_std: float
    rms: float
    residuals: np.ndarray
    params: np.ndarray
    names: tuple[str, ...]
    cov: np.ndarray
    jac: np.ndarray
    jac_k: np.ndarray
    sigma2: float
    gravity: float
    t0: float
    offset: np.ndarray | None = None

    @property
    def fit_k(self) -> bool:
        """Whether k was fitted (one of ``params``)."""
        return "k" in self.names


#: Sample intervals within this share of their mean count as a uniform grid (1 us at 100 Hz:
#: the float rounding of epoch-sized grid times, 2.4e-7 s, is far inside it).
UNIFORM_RTOL = 1e-4


def _steps(t: np.ndarray, max_step: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Integration steps covering the sample times ``t`` (from ``t[0]``) and, per sample, the
    index of its node. Samples uniformly spaced within ``UNIFORM_RTOL`` are the nodes
    themselves, one step of their mean interval each (pre-processing's grid, integrated as it
    always was); otherwise each interval is cut into steps no longer than ``max_step``
    (default: the median interval; 0.1 % longer is not cut)."""
    dt = np.diff(t)
    if len(dt) == 0:
        return np.zeros(0), np.zeros(1, dtype=int)
    h = float(t[-1] - t[0]) / len(dt)
    if max_step is None and np.all(np.abs(dt - h) <= UNIFORM_RTOL * abs(h)):
        return np.full(len(dt), h), np.arange(len(t))
    hmax = float(np.median(dt)) if max_step is None else float(max_step)
    if not (hmax > 0 and np.all(dt > 0)):
        raise ValueError("the sample times must increase")
    parts = np.maximum(1, np.ceil(dt / hmax - 1e-3).astype(int))
    steps = np.repeat(dt / parts, parts)
    nodes = np.concatenate([[0], np.cumsum(parts)])
    return steps, nodes


def fit_drag_flight(
    t: np.ndarray,
    p: np.ndarray,
    *,
    gravity: float = GRAVITY,
    drag_k: float | None = None,
    k_bounds: tuple[float, float] = (0.0, 5.0),
    initial_state: np.ndarray | None = None,
    t0: float | None = None,
    loss: str = "linear",
    f_scale: float | None = None,
    orientations: np.ndarray | Rotation | None = None,
    offset_prior_m: float = 0.1,
    max_step: float | None = None,
) -> DragFit:
    """Least-squares fit of the drag flight ``a = -g e_z - k |v| v`` to positions ``p`` [n, 3]
    at times ``t`` [n] (increasing; uneven spacing and gaps allowed).

    The flight is integrated by RK4 from ``t0`` (default ``t[0]``, the time the fitted state
    refers to) through the sample times: on uniformly spaced samples the steps are the sample
    intervals (as pre-processing always did), otherwise every interval is cut into steps no
    longer than ``max_step`` (default the median interval), so a gap is integrated, not jumped.
    k is fitted within ``k_bounds`` (1/m) when ``drag_k`` is None. ``loss`` and ``f_scale``
    are those of ``scipy.optimize.least_squares`` ("soft_l1" with ``f_scale`` about 2-3 times
    the per-axis noise downweights outliers; default plain least squares).

    ``orientations`` [n] (quaternions x, y, z, w or a Rotation) switch on the pivot mode: the
    samples are a point fixed on the tumbling body, ``p_i = com(t_i) + R_i o``, and the body
    -frame offset ``o`` [3] is fitted with the flight of the centre of mass. A weak prior
    (``o ~ 0 +- offset_prior_m``, weighted like one 1 mm sample per axis) keeps ``o`` at 0
    where the orientation does not change (o and the position are then the same thing).
    """
    t = np.asarray(t, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    if t.ndim != 1 or p.shape != (len(t), 3) or len(t) < 3:
        raise ValueError("need at least 3 samples: t [n], p [n, 3]")
    start = float(t[0]) if t0 is None else float(t0)
    tt = t - start
    steps, nodes = _steps_from(tt, max_step)
    mats = None
    if orientations is not None:
        rot = (
            orientations
            if isinstance(orientations, Rotation)
            else Rotation.from_quat(np.asarray(orientations, dtype=np.float64))
        )
        mats = rot.as_matrix()  # [n, 3, 3]
    model = _FlightModel(steps, nodes, gravity, None if drag_k is None else float(drag_k), mats)
    residuals = _Residuals(model, p, 1e-3 / offset_prior_m)
    x0, lower, upper = _initial_params(model, tt, p, initial_state, k_bounds)
    kw: dict[str, object] = {"loss": loss}
    if f_scale is not None:
        kw["f_scale"] = float(f_scale)
    res = least_squares(
        residuals,
        x0,
        jac=residuals.jacobian,
        bounds=(lower, upper),
        method="trf",
        **kw,
    )
    return _drag_fit(model, residuals, res.x, k_bounds, start)


def _steps_from(tt: np.ndarray, max_step: float | None) -> tuple[np.ndarray, np.ndarray]:
    """``_steps`` of the sample times ``tt`` (relative to the fitted state's time), preceded,
    when the state is not at the first sample, by the steps from the state's time to it."""
    lead = tt[0]
    steps, nodes = _steps(tt - lead, max_step)
    if lead != 0.0:  # the state is at t0, not at the first sample: integrate from t0 to it
        n_lead = max(1, int(np.ceil(abs(lead) / (np.median(np.abs(steps)) if len(steps) else 1))))
        steps = np.concatenate([np.full(n_lead, lead / n_lead), steps])
        nodes = nodes + n_lead
    return steps, nodes


@dataclass(frozen=True)
class _FlightModel:
    """What :func:`fit_drag_flight` fits: the tracked positions a parameter row predicts.

    A row is the state (p, v) [6], then k (1/m) unless ``k_fixed`` gives it, then the pivot
    offset [3] where ``mats`` (the body's rotation matrices [n, 3, 3]) switch the pivot mode
    on; the flight is integrated over ``steps`` and read at the samples' ``nodes``."""

    steps: np.ndarray
    nodes: np.ndarray
    gravity: float
    k_fixed: float | None
    mats: np.ndarray | None

    @property
    def fit_k(self) -> bool:
        """Whether k is a parameter."""
        return self.k_fixed is None

    @property
    def ik(self) -> int:
        """The index of k in a row (-1 when given)."""
        return 6 if self.fit_k else -1

    @property
    def io(self) -> int:
        """The index of the offset's first component in a row (-1 without pivot mode)."""
        return (7 if self.fit_k else 6) if self.mats is not None else -1

    @property
    def n_par(self) -> int:
        """The number of parameters in a row."""
        return 6 + int(self.fit_k) + (3 if self.mats is not None else 0)

    def positions(self, x: np.ndarray, k_over: np.ndarray | None = None) -> np.ndarray:
        """Tracked positions [B, n, 3] of parameter rows ``x`` [B, n_par] (``k_over`` [B]: the
        drag of each row instead of its own or the given one)."""
        x = np.atleast_2d(x)
        if k_over is not None:
            k = k_over
        else:
            k = x[:, self.ik] if self.fit_k else np.full(len(x), self.k_fixed or 0.0)
        pos = integrate(x[:, :6], k, self.gravity, self.steps)[:, self.nodes, :3]
        if self.mats is not None:
            io = self.io
            pos = pos + np.einsum("nij,bj->bni", self.mats, x[:, io : io + 3])
        return pos


class _Residuals:
    """The residuals of a parameter row against the samples ``p`` [n, 3] (flattened, plus the
    offset prior's three in pivot mode, weighted ``prior_w``), with their finite-difference
    Jacobian from the same batched integration, kept for the row last evaluated."""

    EPS = 1e-6

    def __init__(self, model: _FlightModel, p: np.ndarray, prior_w: float) -> None:
        self.model = model
        self.p = p
        self.prior_w = prior_w
        self.cache: dict[bytes, np.ndarray] = {}

    def __call__(self, x: np.ndarray) -> np.ndarray:
        # one batched integration gives the residual and every finite-difference perturbation
        eps, io = self.EPS, self.model.io
        sim = self.model.positions(np.vstack([x, x + eps * np.eye(len(x))]))
        jac = ((sim[1:] - sim[0]) / eps).reshape(len(x), -1).T
        r = (sim[0] - self.p).ravel()
        if self.model.mats is not None:
            jp = np.zeros((3, len(x)))
            jp[:, io : io + 3] = self.prior_w * np.eye(3)
            jac = np.vstack([jac, jp])
            r = np.concatenate([r, self.prior_w * x[io : io + 3]])
        self.cache.clear()
        self.cache[x.tobytes()] = jac
        return r

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """The Jacobian at ``x`` (evaluating the residuals there if they were not)."""
        if x.tobytes() not in self.cache:
            self(x)
        return self.cache[x.tobytes()]


def _initial_params(
    model: _FlightModel,
    tt: np.ndarray,
    p: np.ndarray,
    initial_state: np.ndarray | None,
    k_bounds: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first row (the given state or a per-axis quadratic's, k = 0.15 within its bounds,
    offset 0) and the rows' lower and upper bounds (only k is bounded)."""
    if initial_state is None:
        cq = np.polyfit(tt, p, 2)  # per-axis quadratic: the initial state guess
        guess = np.concatenate([cq[2], cq[1]])
    else:
        guess = np.asarray(initial_state, dtype=np.float64)
    lo_k, hi_k = k_bounds
    parts = [guess]
    if model.fit_k:
        parts.append(np.array([float(np.clip(0.15, lo_k, hi_k))]))
    if model.mats is not None:
        parts.append(np.zeros(3))
    x0 = np.concatenate(parts)
    lower = np.full(model.n_par, -np.inf)
    upper = np.full(model.n_par, np.inf)
    if model.fit_k:
        lower[model.ik], upper[model.ik] = lo_k, hi_k
    return x0, lower, upper


def _drag_fit(
    model: _FlightModel,
    residuals: _Residuals,
    x: np.ndarray,
    k_bounds: tuple[float, float],
    start: float,
) -> DragFit:
    """The :class:`DragFit` of the solution ``x``: residuals, RMS, Gauss-Newton covariance,
    k's standard error (inf where k is given, on a bound or not identified) and the
    residuals' sensitivity to k."""
    n_par, ik, io, fit_k = model.n_par, model.ik, model.io, model.fit_k
    r_all = residuals(x)
    jac = residuals.cache[x.tobytes()]
    r_data = r_all[: residuals.p.size]
    res3 = r_data.reshape(-1, 3)
    rms = float(np.sqrt(np.mean(np.sum(res3**2, axis=1))))
    k = float(x[ik]) if fit_k else (model.k_fixed or 0.0)
    dof = r_data.size - n_par
    sigma2 = float(r_data @ r_data) / dof if dof > 0 else np.inf
    try:
        cov = np.linalg.inv(jac.T @ jac) * sigma2
    except np.linalg.LinAlgError:
        cov = np.full((n_par, n_par), np.nan)
    k_std = np.inf
    lo_k, hi_k = k_bounds
    span = hi_k - lo_k
    if fit_k and dof > 0 and lo_k + 1e-3 * span < k < hi_k - 1e-3 * span:
        if np.isfinite(cov[ik, ik]) and cov[ik, ik] > 0:
            k_std = float(np.sqrt(cov[ik, ik]))
    # the residuals' sensitivity to k (also where k is given): for a given k's uncertainty
    dk = 1e-6
    sim = model.positions(np.vstack([x, x]), k_over=np.array([k, k + dk]))
    jac_k = ((sim[1] - sim[0]) / dk).ravel()
    names = ("px", "py", "pz", "vx", "vy", "vz") + (("k",) if fit_k else ())
    names += ("ox", "oy", "oz") if model.mats is not None else ()
    return DragFit(
        state=x[:6].copy(),
        k=k,
        k_std=k_std,
        rms=rms,
        residuals=res3,
        params=x.copy(),
        names=names,
        cov=cov,
        jac=jac,
        jac_k=jac_k,
        sigma2=sigma2,
        gravity=model.gravity,
        t0=start,
        offset=None if model.mats is None else x[io : io + 3].copy(),
    )


def fit_drag_state(
    tau: np.ndarray,
    p: np.ndarray,
    *,
    gravity: float = GRAVITY,
    drag_k: float | None = None,
    initial_state: np.ndarray | None = None,
    k_bounds: tuple[float, float] = (0.0, 5.0),
    loss: str = "linear",
    f_scale: float | None = None,
) -> tuple[np.ndarray, float, float, float]:
    """:func:`fit_drag_flight` as a tuple: the state (p, v) [6] at ``tau[0]``, k, the RMS
    residual (m) and the standard error of k. ``tau`` may be unevenly spaced."""
    fit = fit_drag_flight(
        tau,
        p,
        gravity=gravity,
        drag_k=drag_k,
        k_bounds=k_bounds,
        initial_state=initial_state,
        loss=loss,
        f_scale=f_scale,
    )
    return fit.state, fit.k, fit.rms, fit.k_std


def fit_parabola_coefficients(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The paper's flight (Fig. 4): x, y linear and z quadratic in ``t``; [3, 3] polynomial
    coefficients, highest power first (x and y with a zero t^2 term)."""
    cx = np.polyfit(t, p[:, 0], 1)
    cy = np.polyfit(t, p[:, 1], 1)
    cz = np.polyfit(t, p[:, 2], 2)
    return np.array([[0.0, *cx], [0.0, *cy], cz])


# ------------------------------------------------------------------------------ uncertainty


def target_covariance(
    fit: DragFit,
    plane_z: float,
    *,
    drag_k_sigma: float | None = None,
    h: float = 0.01,
    max_time: float = 3.0,
    t_min: float = -np.inf,
) -> np.ndarray:
    """Covariance [2, 2] (m^2) of the (x, y) plane crossing of a fitted flight.

    The crossing's Jacobian with respect to the fitted parameters (finite differences, one
    batched integration) propagates the fit's covariance (residual variance times the
    Gauss-Newton inverse; it includes k's uncertainty where k was fitted). Where k was given
    with a standard error ``drag_k_sigma`` (e.g. the session's k and its spread), its effect
    is added: the crossing's total derivative with respect to k, the state re-fitted to the
    same samples at the changed k (``-(Jx'Jx)^-1 Jx' Jk``), times ``drag_k_sigma^2``.
    Raises :class:`NoCrossing` when the fitted flight does not cross the plane."""
    x = fit.params
    n_par = len(x)
    fit_k = fit.fit_k
    ik = fit.names.index("k") if fit_k else -1
    eps = np.full(n_par, 1e-6)
    rows = np.vstack([x, x + np.diag(eps)])
    k_rows = rows[:, ik] if fit_k else np.full(len(rows), fit.k)
    extra = 0
    if not fit_k and drag_k_sigma:
        rows = np.vstack([rows, x])
        k_rows = np.append(k_rows, fit.k + 1e-6)
        extra = 1
    _, pts = plane_crossings(rows[:, :6], k_rows, plane_z, fit.gravity, h=h, max_time=max_time,
                             t_min=t_min)  # fmt: skip
    if not np.isfinite(pts[0]).all():
        raise NoCrossing(f"the fitted flight does not descend through z = {plane_z} m")
    g = ((pts[1 : n_par + 1, :2] - pts[0, :2]) / eps[:, None]).T  # [2, n_par]
    g = np.where(np.isfinite(g), g, 0.0)
    cov = fit.cov if np.isfinite(fit.cov).all() else np.zeros((n_par, n_par))
    out = g @ cov @ g.T
    if extra and drag_k_sigma:
        dc_dk = (pts[-1, :2] - pts[0, :2]) / 1e-6
        jx = fit.jac[: fit.jac_k.size]
        try:
            dx_dk = -np.linalg.lstsq(jx, fit.jac_k, rcond=None)[0]  # state re-fit at k + dk
        except np.linalg.LinAlgError:
            dx_dk = np.zeros(n_par)
        total = dc_dk + g @ dx_dk
        out = out + drag_k_sigma**2 * np.outer(total, total)
    return out


def target_sigma_m(
    fit: DragFit,
    plane_z: float,
    *,
    drag_k_sigma: float | None = None,
    h: float = 0.01,
    max_time: float = 3.0,
    t_min: float = -np.inf,
) -> float:
    """Standard error (m) of the target, the fitted flight's (x, y) crossing of ``plane_z``:
    ``sqrt(trace)`` of :func:`target_covariance` (the rms distance of the crossing from the
    true one expected from the fit's noise and, with ``drag_k_sigma``, a given k's)."""
    c = target_covariance(fit, plane_z, drag_k_sigma=drag_k_sigma, h=h, max_time=max_time,
                          t_min=t_min)  # fmt: skip
    return float(np.sqrt(max(0.0, float(np.trace(c)))))


def flight_tail_error_m(
    t: np.ndarray,
    p: np.ndarray,
    *,
    fraction: float = 2.0 / 3.0,
    gravity: float = GRAVITY,
    drag_k: float | None = None,
    k_bounds: tuple[float, float] = (0.0, 5.0),
    loss: str = "linear",
    f_scale: float | None = None,
) -> float:
    """How well the flight predicts itself: fit the first ``fraction`` of the visible flight
    (by time), and return the RMS distance (m) between the prediction and the samples of the
    rest. NaN when either part has fewer than 3 samples or the fit fails."""
    t = np.asarray(t, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    cut = t[0] + fraction * (t[-1] - t[0])
    head = t <= cut
    if head.sum() < 3 or (~head).sum() < 1:
        return float("nan")
    try:
        fit = fit_drag_flight(t[head], p[head], gravity=gravity, drag_k=drag_k,
                              k_bounds=k_bounds, loss=loss, f_scale=f_scale)  # fmt: skip
    except (ValueError, np.linalg.LinAlgError):
        return float("nan")
    pred = predict_positions(fit, t[~head])
    return float(np.sqrt(np.mean(np.sum((pred - p[~head]) ** 2, axis=1))))


def predict_positions(fit: DragFit, t: np.ndarray, max_step: float = 0.002) -> np.ndarray:
    """Positions [m, 3] of the fitted centre of mass at times ``t`` (on the samples' clock),
    by RK4 from the fitted state (steps of at most ``max_step``) and the cubic Hermite
    between steps."""
    t = np.asarray(t, dtype=np.float64) - fit.t0
    out = np.empty((len(t), 3))
    k = np.array([fit.k])
    for sign in (1.0, -1.0):
        sel = np.flatnonzero(t >= 0) if sign > 0 else np.flatnonzero(t < 0)
        if not len(sel):
            continue
        span = float(np.max(np.abs(t[sel])))
        if span <= 0.0:
            out[sel] = fit.state[:3]
            continue
        n = max(1, int(np.ceil(span / max_step)))
        h = sign * span / n
        traj = integrate(fit.state[None], k, fit.gravity, h, n)[0]
        u = np.abs(t[sel]) / abs(h)
        i = np.minimum(np.floor(u).astype(int), n - 1)
        s = (u - i)[:, None]
        s0, s1 = traj[i], traj[i + 1]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        out[sel] = h00 * s0[:, :3] + h10 * h * s0[:, 3:] + h01 * s1[:, :3] + h11 * h * s1[:, 3:]
    return out


def expected_fit_rms_m(
    position_noise_m: float,
    timing_noise_s: float = 0.0,
    speed_mps: float | np.ndarray = 0.0,
) -> float:
    """RMS residual distance (m) a correct flight fit leaves on samples with per-axis position
    noise ``position_noise_m`` (standard deviation, m) and timing noise ``timing_noise_s``
    (standard deviation of the stamps, s) at ``speed_mps`` (the samples' speeds: their rms is
    used): ``sqrt(3 sigma_p^2 + (v sigma_t)^2)``, since a stamp error moves a sample along its
    velocity. A fit-quality gate at a multiple of this follows the measured noise instead of a
    fixed threshold."""
    v = np.asarray(speed_mps, dtype=np.float64)
    v_rms = float(np.sqrt(np.mean(v**2))) if v.size else 0.0
    return float(math.sqrt(3.0 * position_noise_m**2 + (v_rms * timing_noise_s) ** 2))

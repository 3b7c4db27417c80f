"""Step 4 (paper Eq. 12-15): the events of one demonstration, with thresholds in physical units.

* motion start (Eq. 12): the effector speed first exceeds ``motion_speed_mps`` after the rest,
  traced back to the last sample whose speed was at most ``rest_speed_mps``;
* release (Eq. 13): while the object is in the hand its distance to the effector is constant;
  after release it changes, so the second derivative of the distance jumps. We find the first
  sustained change of the distance by ``release_distance_m`` (growth, or a shrink: an object
  held below the tool and thrown upward first closes on the hand's path) and go back through
  the run of samples where the second derivative exceeds ``release_accel_mps2`` in size. That
  estimate is refined either by ``refine_release_flight`` (default, run by the pipeline once
  the flight is fitted: where the held object's velocity meets the fitted flight's) or by a
  hinge fit of the distance;
* free fall (Eq. 14): the first run after release in which the object's acceleration stays
  within ``freefall_accel_tol_mps2`` of gravity plus a drag deceleration along -v of a physical
  size (k within the bounds of a terminal speed of 4-30 m/s); the search ends ``after_net_s``
  after the net is passed, so a catch, a slide down the net or a drop off it is never taken for
  flight;
* net passed (Eq. 15): the object's coordinate along the throw axis passes the net's (or stops
  within ``net_reach_m`` of it: the net caught its tracked point just short of its origin).

Failures raise ``EventError`` with a short reason code (used in the summary table) and a detail.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_filter

from mimic.preprocess.config import EventsConfig
from mimic.preprocess.signals import rolling_mean, samples, speed, windowed_derivative
from mimic.preprocess.split import runs

#: Unit vector of each throw-axis name.
AXES = {
    "x": np.array([1.0, 0.0, 0.0]),
    "-x": np.array([-1.0, 0.0, 0.0]),
    "y": np.array([0.0, 1.0, 0.0]),
    "-y": np.array([0.0, -1.0, 0.0]),
}


class EventError(Exception):
    """An event of one demonstration could not be found; ``code`` is the summary category."""

    def __init__(
        self, code: str, detail: str, signals: dict[str, np.ndarray] | None = None
    ) -> None:
        self.code = code
        self.detail = detail
        self.signals = signals or {}  # what was computed before the failure (for the figures)
        super().__init__(f"{code}: {detail}")


@dataclass
class Events:
    """Grid indices and recording-clock times of one demonstration's events."""

    motion_start: int
    release_time: float
    release_index: int  # first grid index at or after the release time
    freefall: tuple[int, int]  # half-open grid index range of the free-fall segment
    net_passed: int  # grid index of the first sample past the net
    net_passed_time: float
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # for the figures
    signal_offset: int = 0  # grid index of the signals' first sample


def effector_speed(p_eff: np.ndarray, dt: float, cfg: EventsConfig) -> np.ndarray:
    """Speed of the smoothed effector (m/s), Eq. 10-11."""
    sm = rolling_mean(p_eff, samples(cfg.smooth_s, dt) | 1)
    return speed(sm, dt, samples(cfg.derivative_s, dt))


def find_motion_start(
    v: np.ndarray,
    lo: int,
    hi: int,
    cfg: EventsConfig,
    rest_end: int | None = None,
    cut: bool = False,
) -> int:
    """Eq. 12: index of motion start within ``[lo, hi)`` of the effector speed ``v`` (m/s).

    ``rest_end``: where the rest before it ends; the rest level is then at least twice the
    median speed measured during that rest, so mocap noise that keeps a resting tool's
    measured speed above ``rest_speed_mps`` does not hide the rest.
    ``cut``: the segment is a window cut around the throw with little or no rest in it: the
    rest level is then at least ``rest_noise_factor`` times the slowest speed before the motion,
    and a window that is already moving fast at its first sample starts there."""
    seg = v[lo:hi]
    if cut:
        with np.errstate(invalid="ignore"):
            fast = np.flatnonzero(seg > cfg.motion_speed_mps)
        if not len(fast):
            raise EventError("no_motion", f"the effector never exceeds {cfg.motion_speed_mps} m/s")
        pre = seg[: fast[0]]
        if not np.isfinite(pre).any():
            return lo + int(fast[0]) if not len(pre) else lo + int(np.argmax(np.isfinite(seg)))
        level = max(cfg.rest_speed_mps, cfg.rest_noise_factor * float(np.nanmin(pre)))
        with np.errstate(invalid="ignore"):
            slow = np.flatnonzero(pre <= level)
        return lo + int(slow[-1]) if len(slow) else lo
    rest = cfg.rest_speed_mps
    if rest_end is not None and rest_end > lo:
        during = v[lo:rest_end]
        during = during[np.isfinite(during)]
        if len(during):
            rest = max(rest, cfg.rest_noise_factor * float(np.median(during)))
    # a "rest" that moves (a datum inside the throws) must not reach the motion threshold:
    # still and fast samples stay apart, so a still sample always precedes the motion
    rest = min(rest, cfg.motion_speed_mps)
    with np.errstate(invalid="ignore"):
        still = np.flatnonzero(seg <= rest)
        if not len(still):
            raise EventError("no_motion", "the effector never rests after reaching the datum")
        fast = np.flatnonzero(seg[still[0] :] > cfg.motion_speed_mps)
        if not len(fast):
            raise EventError("no_motion", f"the effector never exceeds {cfg.motion_speed_mps} m/s")
        i_fast = still[0] + fast[0]
        before = np.flatnonzero(seg[:i_fast] <= rest)
    return lo + int(before[-1])


def _hinge_onset(t: np.ndarray, d: np.ndarray, lo: float, hi: float, step: float) -> float:
    """Onset time of growth in ``d(t)``: least squares over candidate onsets ``tr`` in [lo, hi] of
    ``d = c0`` before ``tr`` and ``c0 + c1 h + c2 h^2 + c3 h^3`` after (``h = t - tr``)."""
    cand = np.arange(lo, hi + step / 2, step)
    h = np.clip(t[None, :] - cand[:, None], 0.0, None)  # [C, n]
    X = np.stack([np.ones_like(h), h, h**2, h**3], axis=-1)  # [C, n, 4]
    XtX = np.einsum("cni,cnj->cij", X, X) + 1e-12 * np.eye(4)
    Xty = np.einsum("cni,n->ci", X, d)
    beta = np.linalg.solve(XtX, Xty[..., None])[..., 0]
    resid = d[None, :] - np.einsum("cni,ci->cn", X, beta)
    sse = np.sum(resid**2, axis=1)
    return float(cand[int(np.argmin(sse))])


def find_release(
    times: np.ndarray,
    p_eff: np.ndarray,
    p_obj: np.ndarray,
    start: int,
    stop: int,
    dt: float,
    cfg: EventsConfig,
) -> tuple[float, dict[str, np.ndarray]]:
    """Eq. 13: release time (recording clock) between grid indices ``start`` and ``stop``."""
    d = np.linalg.norm(p_obj - p_eff, axis=1)
    k = samples(cfg.derivative_s, dt)
    d_s = rolling_mean(d, samples(cfg.smooth_s, dt) | 1)
    dd = windowed_derivative(windowed_derivative(d_s, dt, k), dt, k)
    hold = d[max(0, start - samples(cfg.hold_window_s, dt)) : start + 1]
    hold = hold[np.isfinite(hold)]
    sig = {"distance": d, "distance_dd": dd}
    if not len(hold):
        raise EventError("tracking_lost", "object not tracked at motion start")
    d0 = float(np.median(hold))
    stop = min(stop, start + samples(cfg.max_throw_s, dt))
    with np.errstate(invalid="ignore"):
        # the distance leaves its held value either way: a bottle held below the tool and
        # thrown upward first closes on the hand's path (the distance shrinks), then grows
        grown = np.abs(d - d0) > cfg.release_distance_m
    grown[:start] = False
    grown[stop:] = False
    sustain = samples(cfg.release_sustain_s, dt)
    cands = [a for a, b in runs(grown) if b - a >= sustain]
    if not cands:
        lost = ~np.isfinite(d[start:stop])
        if lost.sum() * dt > cfg.occluded_min_s:
            t_lost = times[start + int(np.flatnonzero(lost)[0])]
            raise EventError(
                "flight_occluded",
                f"object not tracked from t={t_lost:.3f} s, no release or flight seen",
                sig,
            )
        raise EventError("no_release", "the object never leaves the effector (no release)", sig)
    i_c = cands[0]
    # back through the run where the distance's second derivative exceeds the threshold
    i_r = i_c
    with np.errstate(invalid="ignore"):
        while i_r - 1 > start and abs(dd[i_r - 1]) > cfg.release_accel_mps2:
            i_r -= 1
    t_r = float(times[i_r])
    # "flight" refines later (pipeline), from this conservative estimate: the growth was seen, so
    # the release lies before it and the free-fall search that starts here sees no held samples
    if cfg.refine_release == "hinge":
        # candidates from well before the growth was seen (the separation starts slowly: the
        # object leaves with the hand's velocity) up to where it was seen
        c0 = max(start, min(i_r, i_c - samples(cfg.refine_lead_s, dt)))
        w0 = max(start, c0 - samples(cfg.hinge_margin_s, dt))
        w1 = min(len(d), i_c + samples(cfg.refine_after_s, dt))
        tt, dw = times[w0:w1], d[w0:w1]
        ok = np.isfinite(dw)
        if ok.sum() >= 8:
            t_ref = float(tt[0])  # fit on times relative to the window: no epoch cancellation
            lo = max(float(times[c0]), float(tt[ok][1])) - t_ref
            hi = float(times[i_c]) - t_ref
            if hi > lo:
                t_r = t_ref + _hinge_onset(tt[ok] - t_ref, dw[ok], lo, hi, step=cfg.hinge_step_s)
    return t_r, sig


#: The widest quadratic around the velocity match, in samples a side (noisy recordings).
MAX_RELEASE_HALF = 10


def drag_deviation(
    acc: np.ndarray, vel: np.ndarray, gravity: float, k_bounds: tuple[float, float]
) -> np.ndarray:
    """How far (m/s^2) accelerations [N, 3] are from free flight with air drag of a physical
    size: ``min over k in k_bounds of |a + g e_z + k |v| v|`` (the best k has a closed form,
    clipped to the bounds). A held object (hand acceleration instead of gravity), an impact, or
    a slide down the net at constant speed (which only an absurd k would explain) stands out."""
    ad = acc + np.array([0.0, 0.0, gravity])
    with np.errstate(invalid="ignore", divide="ignore"):
        sp = np.linalg.norm(vel, axis=1)
        k = np.clip(-np.einsum("ij,ij->i", ad, vel) / sp**3, *k_bounds)
        k = np.where(np.isfinite(k), k, k_bounds[0])
    return np.linalg.norm(ad + (k * sp)[:, None] * vel, axis=1)


def refine_release_flight(
    times: np.ndarray,
    attached: np.ndarray,
    flight_velocity: np.ndarray,
    dt: float,
    cfg: EventsConfig,
    flight_position: np.ndarray | None = None,
    latest: float = np.inf,
    observed: np.ndarray | None = None,
) -> float | None:
    """Release time where the held object's velocity meets its free-flight velocity
    (:func:`_velocity_match`; ``observed``, the object's own samples on the same grid, says
    how far the position gap can be trusted); where no velocity match is found (too few or
    too noisy velocity samples: a forward-filled grid's staircase), where the held object
    comes closest to the flight traced back in position (given ``flight_position``; the caller
    flags a closest approach that is not a meeting). None when neither is found."""
    t = _velocity_match(
        times, attached, flight_velocity, dt, cfg, flight_position, latest, observed
    )
    if t is not None or flight_position is None:
        return t
    gap = np.linalg.norm(attached - flight_position, axis=1)
    gap = np.where(np.isfinite(gap) & (times <= latest), gap, np.inf)
    return _parabola_minimum(times, gap, int(np.argmin(gap)), dt)


def _parabola_minimum(times: np.ndarray, values: np.ndarray, j: int, dt: float) -> float | None:
    """The time of the minimum of a parabola through sample ``j`` of ``values`` and its two
    neighbours (within half a step of ``times[j]``); None at an edge or beside an untracked
    sample."""
    if not (0 < j < len(times) - 1 and np.isfinite(values[j - 1 : j + 2]).all()):
        return None
    v0, v1, v2 = values[j - 1], values[j], values[j + 1]
    curv = v0 - 2 * v1 + v2
    shift = 0.5 * (v0 - v2) / curv if curv > 0 else 0.0
    return float(times[j] + np.clip(shift, -0.5, 0.5) * dt)


def _velocity_match(
    times: np.ndarray,
    attached: np.ndarray,
    flight_velocity: np.ndarray,
    dt: float,
    cfg: EventsConfig,
    flight_position: np.ndarray | None = None,
    latest: float = np.inf,
    observed: np.ndarray | None = None,
) -> float | None:
    """The velocity match of :func:`refine_release_flight`.

    ``attached`` [n, 3]: where the object would be if still held (effector pose applied to the
    object's offset in the effector frame, taken at rest); ``flight_velocity`` [n, 3]: velocity
    of the fitted drag flight extrapolated back over the same grid times. The object leaves the
    hand with the hand's velocity, so ``dv = v_held - v_flight`` crosses zero at release, with
    slope (hand acceleration + g + drag) that gravity keeps away from zero: a first-order
    crossing, located far better than the second-order onset of the distance growth. A quadratic
    is fitted to ``dv`` around its smallest sample and its closest approach to zero is the time.
    With ``flight_position`` [n, 3] (the fitted flight's positions on the same grid), the hand
    may pass the flight's velocity more than once in the window (a wind-up whose velocity
    happens to match the traced-back flight's): of the local minima of ``|dv|`` the one where
    the held object is also nearest the flight in position is taken, since at release both
    position and velocity agree. ``latest``: the release cannot come after this time (the
    distance growth that Eq. 13 saw): matches after it are not candidates. None when too few
    samples are tracked.

    Velocity alone can mislead: where the hand's turn stops as it lets go (or the tracked point
    is off the grip), the held point's velocity jumps at release and ``|dv|`` has no zero, only
    a flat trough tens of ms wide. The position gap has no such jump (the object does not
    teleport), but it carries any error of the held offset. With ``observed`` (the object's
    samples), their residuals against the held model just before the candidate and against
    the flight just after it, ``beta``, say how far the gap can be trusted: candidates and the
    final time minimise ``|dv|^2 + w |gap|^2`` with ``w = (release_velocity_scale_mps /
    beta)^2`` (``beta`` at least 1 mm).
    """
    # no smoothing here: the hand's speed peaks near release, and a wide window would shave the
    # peak (a bias of ~0.1 m/s); the line fit below averages the noise instead
    v_held = windowed_derivative(attached, dt, max(1, samples(cfg.derivative_s, dt) // 3))
    dv = v_held - flight_velocity
    ok = np.isfinite(dv).all(axis=1)
    if ok.sum() < 6:
        return None
    mag = np.where(ok, np.linalg.norm(np.where(ok[:, None], dv, 0.0), axis=1), np.inf)
    mag = np.where(times <= latest, mag, np.inf)
    if not np.isfinite(mag).any():
        return None
    i0, w, half = _pick_match(times, attached, flight_position, observed, mag, dt, cfg)
    sel = np.arange(max(0, i0 - half), min(len(times), i0 + half + 1))
    sel = sel[ok[sel]]
    if len(sel) < 4:
        return None
    tau = times[sel] - times[i0]
    # a quadratic per component: the hand's jerk curves dv, and a line would shift the crossing
    coef = np.polyfit(tau, dv[sel], 2 if len(sel) >= 6 else 1)
    fine = np.linspace(tau[0], tau[-1], 1 + int(round((tau[-1] - tau[0]) / 1e-4)))
    model = np.stack([np.polyval(coef[:, j], fine) for j in range(3)], axis=1)
    cost = np.einsum("ij,ij->i", model, model)
    if w > 0 and flight_position is not None:
        g = attached - flight_position
        gf = np.stack([np.interp(fine + times[i0], times, g[:, j]) for j in range(3)], axis=1)
        with_gap = cost + w * np.einsum("ij,ij->i", gf, gf)
        cost = with_gap if np.isfinite(with_gap).all() else cost  # an untracked gap: velocity
    t_star = float(fine[int(np.argmin(cost))])
    if t_star in (fine[0], fine[-1]):
        # no minimum of the local model inside its window (a mistimed sample bends it): the
        # sample nearest the match, refined by a parabola through it and its neighbours
        return _parabola_minimum(times, mag, i0, dt)
    return float(times[i0] + t_star)


def _pick_match(
    times: np.ndarray,
    attached: np.ndarray,
    flight_position: np.ndarray | None,
    observed: np.ndarray | None,
    mag: np.ndarray,
    dt: float,
    cfg: EventsConfig,
) -> tuple[int, float, int]:
    """The sample the velocity match is refined around, the weight of the squared position gap
    against the squared velocity mismatch, and the half-width (samples) of the quadratic: see
    :func:`_velocity_match`. Without ``flight_position``: the smallest ``|dv|``, no gap."""
    half = max(4, samples(cfg.flight_refine_half_s, dt))  # >= 4 a side: 50-60 Hz need them
    i0 = int(np.argmin(mag))
    if flight_position is None:
        return i0, 0.0, half
    gap = np.linalg.norm(attached - flight_position, axis=1)
    inner = mag[1:-1]
    minima = np.flatnonzero((inner <= mag[:-2]) & (inner <= mag[2:]) & np.isfinite(inner)) + 1
    minima = minima[np.isfinite(gap[minima])]
    if not len(minima):
        return i0, 0.0, half
    i0 = int(minima[np.argmin(gap[minima])])
    if observed is None:
        return i0, 0.0, half
    beta = _gap_uncertainty(times, observed, attached, flight_position, i0, dt)
    w = (cfg.release_velocity_scale_mps / beta) ** 2
    # noisy samples (stamps with no camera lattice): a wider quadratic averages them
    widen = _sample_scatter(times, observed - flight_position, i0, dt) / cfg.release_fit_noise_m
    half = int(min(MAX_RELEASE_HALF, max(half, round(half * widen))))
    return int(minima[np.argmin(mag[minima] ** 2 + w * gap[minima] ** 2)]), w, half


def _gap_uncertainty(
    times: np.ndarray,
    observed: np.ndarray,
    attached: np.ndarray,
    flight_position: np.ndarray,
    i0: int,
    dt: float,
) -> float:
    """How precisely the gap between the held object and the flight traced back is known near a
    candidate release ``i0`` (m, at least 1 mm; 1 m where nothing is tracked): the gap is the
    held model's error plus the flight's, so the RMS of the object's samples against the held
    model in the ten samples before ``i0`` and against the flight in the ten after, combined."""

    def rms(mask: np.ndarray, model: np.ndarray) -> float:
        r = np.linalg.norm(observed[mask] - model[mask], axis=1)
        r = r[np.isfinite(r)]
        return float(np.mean(r**2)) if len(r) else 1.0

    after = (times > times[i0] + 1.5 * dt) & (times < times[i0] + 10.5 * dt)
    before = (times < times[i0] - 1.5 * dt) & (times > times[i0] - 10.5 * dt)
    return max(float(np.sqrt(rms(after, flight_position) + rms(before, attached))), 1e-3)


def _sample_scatter(times: np.ndarray, resid: np.ndarray, i0: int, dt: float) -> float:
    """Sample-to-sample scatter (m) of the residuals ``resid`` [n, 3] in the 14 samples after
    ``i0``: the RMS second difference over sqrt(6), which a smooth bias (an offset pivot) does
    not raise but noise does. 0 with too few tracked samples."""
    after = (times > times[i0] + 1.5 * dt) & (times < times[i0] + 15.5 * dt)
    r = resid[after]
    r = r[np.isfinite(r).all(axis=1)]
    if len(r) < 5:
        return 0.0
    return float(np.sqrt(np.mean(np.sum(np.diff(r, 2, axis=0) ** 2, axis=1)) / 6.0))


def local_quadratic_derivatives(
    p: np.ndarray, dt: float, window: int
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration [N, 3] from a local quadratic fit over ``window`` samples
    (Savitzky-Golay, ``scipy.signal.savgol_filter``). Its support is half that of a smoothed
    double Eq. 11 derivative, so a short flight before a catch keeps most of its samples.
    Outputs whose window touches a NaN sample are NaN."""
    window = max(5, window | 1)
    bad = ~np.isfinite(p).all(axis=1)
    if len(p) < window:
        nan = np.full(p.shape, np.nan)
        return nan, nan.copy()
    filled = np.where(bad[:, None], 0.0, p)
    vel = savgol_filter(filled, window, 2, deriv=1, delta=dt, axis=0, mode="interp")
    acc = savgol_filter(filled, window, 2, deriv=2, delta=dt, axis=0, mode="interp")
    touched = np.convolve(bad.astype(float), np.ones(window), mode="same") > 0
    vel[touched] = np.nan
    acc[touched] = np.nan
    return vel, acc


def find_freefall(
    times: np.ndarray,
    p_obj: np.ndarray,
    release_time: float,
    stop: int,
    dt: float,
    cfg: EventsConfig,
    k_bounds: tuple[float, float] = (0.0, np.inf),
    noise_accel: float = 0.0,
) -> tuple[tuple[int, int], np.ndarray]:
    """Eq. 14: the first free-fall run (half-open grid indices) after the release time, before
    grid index ``stop`` (the caller ends the search soon after the net passage)."""
    vel, acc = local_quadratic_derivatives(p_obj, dt, 2 * samples(cfg.derivative_s, dt) + 1)
    dev = drag_deviation(acc, vel, cfg.gravity, k_bounds)
    i0 = int(np.searchsorted(times, release_time + cfg.freefall_skip_s - 1e-9))
    i1 = min(stop, i0 + samples(cfg.max_throw_s, dt))
    with np.errstate(invalid="ignore"):
        # the tolerance never lies inside the noise of the acceleration estimate itself
        ok = dev[i0:i1] < max(cfg.freefall_accel_tol_mps2, cfg.freefall_noise_factor * noise_accel)
    finite = np.isfinite(p_obj[i0:i1]).all(axis=1)
    # close one- or two-sample noise holes between tracked samples
    for a, b in runs(~ok):
        if 0 < a and b < len(ok) and b - a <= 2 and finite[a:b].all():
            ok[a:b] = True
    ok &= finite
    need = samples(cfg.min_freefall_s, dt)
    good = [(a, b) for a, b in runs(ok) if b - a >= need]
    if not good:
        longest = max((b - a for a, b in runs(ok)), default=0) * dt
        raise EventError(
            "flight_occluded",
            f"no free-fall segment of {cfg.min_freefall_s:.2f} s after release "
            f"(longest {longest:.2f} s)",
        )
    a, b = good[0]
    return (i0 + a, i0 + b), dev


def _stopped_at_net(s: np.ndarray, s_net: float, reach: float) -> np.ndarray:
    """Where an object that travelled toward the net stops within ``reach`` of its coordinate
    ``s_net`` along the throw axis (``s``: the object's coordinate on that axis): a net catches
    the tracked point a few cm short of its own body's origin, and a flight that reaches the net
    and stops there has passed it. The indices from its first sample within 1 cm of its furthest
    point on (empty when it fell short by more, or barely moved toward the net after ``s``'s
    first sample, the release Eq. 13 saw, which may lag the true one by a good part of a short
    flight)."""
    ok = np.isfinite(s)
    if ok.sum() < 2:
        return np.array([], dtype=int)
    far = float(np.max(s[ok]))
    first = float(s[ok][0])
    if s_net - far > reach or far - first < 0.5 * reach:
        return np.array([], dtype=int)
    with np.errstate(invalid="ignore"):
        return np.flatnonzero(s >= far - 0.01)


def find_net_passed(
    times: np.ndarray,
    p_obj: np.ndarray,
    net_xyz: np.ndarray,
    start: int,
    stop: int,
    cfg: EventsConfig,
) -> tuple[int, float]:
    """Eq. 15: first grid index (and interpolated time) where the object passes the net."""
    if cfg.throw_axis == "auto":  # the pipeline resolves it; standalone: toward the net
        first = p_obj[start:stop][np.isfinite(p_obj[start:stop]).all(axis=1)][:1]
        d = (net_xyz - first[0])[:2] if len(first) else np.array([-1.0, 0.0])
        axis = max(AXES.values(), key=lambda a: float(a[:2] @ d))
    else:
        axis = AXES[cfg.throw_axis]
    s = p_obj[start:stop] @ axis
    s_net = float(net_xyz @ axis)
    with np.errstate(invalid="ignore"):
        past = np.flatnonzero(s >= s_net)
    if not len(past):
        past = _stopped_at_net(s, s_net, cfg.net_reach_m)
    if not len(past):
        raise EventError("net_not_passed", "the object never passes the net")
    i = int(past[0])
    t = float(times[start + i])
    if i > 0 and np.isfinite(s[i - 1]) and s[i] > s[i - 1]:
        frac = (s_net - s[i - 1]) / (s[i] - s[i - 1])
        t = float(times[start + i - 1] + frac * (times[start + i] - times[start + i - 1]))
    return start + i, t

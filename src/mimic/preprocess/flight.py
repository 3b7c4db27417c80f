"""Each demonstration's flight (paper Fig. 4 and the release it starts from): the free drag
fit with its fit-quality gate, both target fits, and the release refined where the held object
and the fitted flight meet."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.flight import (
    expected_fit_rms_m,
    fit_drag_flight,
    flight_tail_error_m,
    predict_positions,
    target_sigma_m,
)
from mimic.preprocess.analysis import DemoAnalysis
from mimic.preprocess.config import EventsConfig, SessionConfig, TargetConfig
from mimic.preprocess.events import Events, refine_release_flight
from mimic.preprocess.resample import Grid
from mimic.preprocess.signals import samples
from mimic.preprocess.target import (
    TargetError,
    fit_drag_state,
    fit_flight,
    integrate_drag,
)


def fit_gate(tg: TargetConfig, timing_noise_s: float, state: np.ndarray) -> float:
    """The fit-quality gate (m) for a flight through ``state`` (p, v): ``max_fit_rms_m``, or
    ``fit_noise_factor`` times the rms a true flight leaves on this recording where that is
    larger (:func:`mimic.flight.expected_fit_rms_m` at the flight's speed)."""
    speed = float(np.linalg.norm(state[3:]))
    noise = expected_fit_rms_m(tg.position_noise_m, timing_noise_s, speed)
    return max(tg.max_fit_rms_m, tg.fit_noise_factor * noise)


def fit_free_flight(
    d: DemoAnalysis,
    times: np.ndarray,
    po: np.ndarray,
    ev: EventsConfig,
    tg: TargetConfig,
    k_bounds: tuple[float, float],
    dt: float,
    timing_noise_s: float = 0.0,
) -> tuple[np.ndarray, float, float]:
    """Free drag fit (state, k, k's standard error) of a demonstration's free-fall samples.

    The gate is ``max_fit_rms_m``, or ``fit_noise_factor`` times the rms that a true flight
    leaves on this recording where that is larger (:func:`expected_fit_rms`: stamps a few ms
    off at throwing speed move a sample by centimetres; that is noise, not a contact).
    While the fit leaves an RMS residual above the gate the segment's end is cut back
    (by a tenth at a time, never below ``min_freefall_s``): the samples closest to a contact
    are the ones a smoothed acceleration test misses. A flight that never fits is rejected
    ("bad_flight_fit"): kept, it would put the target where the net is.
    """
    e = d.events
    assert e is not None
    a, b = e.freefall
    need = samples(ev.min_freefall_s, dt)
    rms = np.inf

    def fit(lo: int, hi: int) -> tuple[np.ndarray, float, float, float]:
        return fit_drag_state(times[lo:hi] - times[lo], po[lo:hi], gravity=ev.gravity,
                              k_bounds=k_bounds)  # fmt: skip

    state, k, rms, k_std = fit(a, b)
    gate = fit_gate(tg, timing_noise_s, state)
    d.info.extra["fit_gate_m"] = gate
    while rms > gate:
        cut = max(1, (b - a) // 10)
        if b - a - cut < need:
            raise TargetError(
                "bad_flight_fit",
                f"the free-fall samples are not a drag flight (fit rms {100 * rms:.1f} cm > "
                f"{100 * gate:.1f} cm over {(b - a) * dt:.2f} s)",
            )
        # cut the end that fits worse: the tail near a contact, or the head near the hand
        head, tail = fit(a + cut, b), fit(a, b - cut)
        if head[2] < tail[2]:
            a, (state, k, rms, k_std) = a + cut, head
        else:
            b, (state, k, rms, k_std) = b - cut, tail
    if (a, b) != e.freefall:
        e.freefall = (a, b)
        d.info.extra["freefall"] = [float(times[a]), float(times[b - 1])]
    if np.isfinite(k_std):
        k_std = max(k_std, _jackknife_k_std(times[a:b] - times[a], po[a:b], ev, k_bounds, state))
    return state, k, k_std


#: Blocks of the delete-a-block jackknife of a flight's drag coefficient.
JACKKNIFE_BLOCKS = 5


def _jackknife_k_std(
    tau: np.ndarray, p: np.ndarray, ev: EventsConfig, k_bounds: tuple[float, float],
    state: np.ndarray,
) -> float:  # fmt: skip
    """The delete-a-block jackknife standard error of a flight's k (``JACKKNIFE_BLOCKS``
    contiguous blocks, each left out once). The fit's own error assumes independent white
    residuals; a grid interpolated between ~25 poses a second repeats each sample's timing error
    over several rows, and one mistimed or contaminated sample moves k far more than that error
    says. The jackknife sees both; where it is smaller the fit's own error stands. 0 when too
    few samples are tracked."""
    ok = np.isfinite(p).all(axis=1)
    tau, p = tau[ok], p[ok]
    if len(tau) < 2 * JACKKNIFE_BLOCKS:
        return 0.0
    blocks = np.array_split(np.arange(len(tau)), JACKKNIFE_BLOCKS)
    ks = []
    for drop in blocks:
        keep = np.setdiff1d(np.arange(len(tau)), drop)
        sub = tau[keep] - tau[keep[0]]
        warm = None if keep[0] else state
        try:
            ks.append(fit_drag_state(sub, p[keep], gravity=ev.gravity, k_bounds=k_bounds,
                                     initial_state=warm)[1])  # fmt: skip
        except (ValueError, np.linalg.LinAlgError):
            return 0.0
    g = len(ks)
    return float(np.sqrt((g - 1) / g * np.sum((np.asarray(ks) - np.mean(ks)) ** 2)))


def grow_flight(
    times: np.ndarray,
    po: np.ndarray,
    start: int,
    end: int,
    stop: int,
    ev: EventsConfig,
    tg: TargetConfig,
    k_bounds: tuple[float, float],
    timing_noise_s: float,
) -> int:
    """The end (exclusive grid index) of a flight that starts at ``start``: the samples from
    ``end`` on join while a drag fit of the samples so far predicts them within
    ``fit_noise_factor`` times the recording's noise (:func:`mimic.flight.expected_fit_rms_m`,
    and at least ``max_fit_rms_m``), up to ``stop``: each round fits once, accepts every sample
    up to the first it does not predict, and refits, until no sample joins. A catch, a bounce or
    a slide down the net leaves the predicted flight at once; the net body's own position need
    not mark where the flight ends (a chute catches the object well past it)."""
    b = end
    tracked = np.isfinite(po).all(axis=1)
    lost = np.flatnonzero(~tracked[b:stop])
    stop = b + int(lost[0]) if len(lost) else stop  # never across a tracking loss
    warm = None
    while b < stop:
        sel = np.arange(start, b)
        sel = sel[tracked[sel]]
        if len(sel) < 4:
            break
        t0 = float(times[sel[0]])
        try:
            fit = fit_drag_flight(times[sel] - t0, po[sel], gravity=ev.gravity, k_bounds=k_bounds,
                                  initial_state=warm)  # fmt: skip
        except (ValueError, np.linalg.LinAlgError):
            break
        warm = fit.state
        cand = np.arange(b, stop)
        pred = predict_positions(fit, times[cand] - t0)
        gate = fit_gate(tg, timing_noise_s, fit.state)
        miss = np.linalg.norm(po[cand] - pred, axis=1) > gate
        joined = int(np.argmax(miss)) if miss.any() else len(cand)
        if joined == 0:
            break
        b += joined
    return b


def fit_targets(
    d: DemoAnalysis,
    times: np.ndarray,
    po: np.ndarray,
    k: float,
    warm: np.ndarray | None,
    ev: EventsConfig,
    tg: TargetConfig,
) -> dict[str, TargetError]:
    """Both flight fits (parabola, drag with ``k``) of the free-fall segment and their targets;
    the errors of the methods that failed."""
    assert d.events is not None
    tau, p, tau_min = flight_samples(d.events, times, po)
    errors: dict[str, TargetError] = {}
    for method in ("parabola", "drag"):
        try:
            d.fits[method] = fit_flight(
                method,
                tau,
                p,
                tg.plane_z,
                gravity=ev.gravity,
                drag_k=k,
                max_extrapolation_s=tg.max_extrapolation_s,
                tau_min=tau_min,
                initial_state=warm if method == "drag" else None,
            )
            d.info.extra[f"target_{method}"] = d.fits[method].target.tolist()
        except TargetError as exc:
            d.fits.pop(method, None)
            errors[method] = exc
            d.info.extra[f"target_{method}"] = None
    return errors


def held_offset(
    d: DemoAnalysis, grid: Grid, config: SessionConfig, po: np.ndarray | None = None
) -> np.ndarray | None:
    """The object's position in the effector frame while held (m): the median over the
    demonstration's tracked samples in the ``hold_window_s`` before its motion start, None
    where none is tracked. Only the demonstration's own samples: a grid of cut windows skips
    the untracked time between them, so the indices before a window's start are another's."""
    if d.motion_start is None:
        return None
    dt = 1.0 / config.resample.rate_hz
    pe, qe = grid.positions["effector"], grid.orientations["effector"]
    po = grid.positions["object"] if po is None else po
    ms = d.motion_start
    rest = slice(max(d.segment.rest_start, ms - samples(config.events.hold_window_s, dt)), ms + 1)
    ok = np.isfinite(pe[rest]).all(1) & np.isfinite(qe[rest]).all(1) & np.isfinite(po[rest]).all(1)
    if not ok.any():
        return None
    rot = Rotation.from_quat(qe[rest][ok])
    return np.median(rot.inv().apply(po[rest][ok] - pe[rest][ok]), axis=0)


def refine_release(
    d: DemoAnalysis,
    times: np.ndarray,
    grid: Grid,
    config: SessionConfig,
    po: np.ndarray | None = None,
    session_offset: np.ndarray | None = None,
) -> int | None:
    """Replace the Eq. 13 release time by the held/flying switch (events.refine_release_flight);
    the held offset is the demonstration's own, else the session's (``session_offset``).

    Returns the grid index the free-fall segment must start from when the release falls after
    its first sample (held samples that passed the drag test at a low rate), else None."""
    e, fit = d.events, d.fits["drag"]
    assert e is not None and fit.state is not None and d.motion_start is not None
    dt = 1.0 / config.resample.rate_hz
    pe, qe = grid.positions["effector"], grid.orientations["effector"]
    po = grid.positions["object"] if po is None else po  # the centre of mass where it differs
    ms = d.motion_start
    own = held_offset(d, grid, config, po)
    r_local = own if own is not None else session_offset
    if r_local is None:
        return None
    d.info.extra["object_offset"] = r_local.tolist()  # object in the effector frame, held (m)
    if own is None:
        d.info.extra["object_offset_from"] = "session"
    f0 = e.freefall[0]
    ev = config.events
    lo = max(ms + 1, min(e.release_index, f0) - samples(ev.refine_lead_s, dt))
    hi = min(len(times), f0 + samples(ev.refine_after_s + ev.freefall_lookback_s, dt))
    if hi - lo < 6:
        return None
    win = slice(lo, hi)
    att = np.full((hi - lo, 3), np.nan)
    good = np.isfinite(pe[win]).all(1) & np.isfinite(qe[win]).all(1)
    if good.any():
        att[good] = pe[win][good] + Rotation.from_quat(qe[win][good]).apply(r_local)
    k = np.array([fit.drag_k or 0.0])
    g = config.events.gravity
    flight = _flight_on_grid(fit.state, float(k[0]), g, times, f0, lo, hi)
    latest = float(d.info.extra.get("release_eq13_time", np.inf))
    t_r = refine_release_flight(
        times[win], att, flight[:, 3:], dt, config.events, flight[:, :3], latest, po[win]
    )
    ev = config.events
    flags = d.info.extra.setdefault("flags", [])
    # a refinement repeated on a new fit says its own findings once, for the last fit
    flags[:] = [f for f in flags if not f.startswith("release_inconsistent")]
    if t_r is None or not times[lo] < t_r < times[hi - 1]:
        raise TargetError(
            "release_unexplained",
            "the fitted flight never meets the object as held by the effector (no release)",
        )
    # evidence that agrees: at the refined time the flight traced back meets the held object
    # in position too, and the distance-growth estimate (Eq. 13) follows it closely
    t_w = times[win]
    gap_xyz = [np.interp(t_r, t_w, flight[:, i] - att[:, i]) for i in range(3)]
    gap = float(np.linalg.norm(gap_xyz))
    lag = float(d.info.extra.get("release_eq13_time", t_r)) - t_r
    d.info.extra["release_gap_m"] = gap
    if not np.isfinite(gap) or gap > ev.release_gap_m:
        flags.append(
            f"release_inconsistent: the flight traced back to the release passes {100 * gap:.1f}"
            f" cm from the held object (limit {100 * ev.release_gap_m:.1f} cm)"
        )
    if abs(lag) > ev.release_disagree_s:
        flags.append(
            f"release_inconsistent: Eq. 13 release {1000 * lag:+.0f} ms from the flight's "
            f"(limit {1000 * ev.release_disagree_s:.0f} ms)"
        )
    e.release_time = t_r
    e.release_index = int(np.searchsorted(times, t_r - 1e-9))
    d.info.release_time = t_r
    d.info.extra["release_method"] = "flight"
    if t_r <= times[f0]:
        return None
    start = int(np.searchsorted(times, t_r + ev.freefall_skip_s - 1e-9))
    end = e.freefall[1]
    if d.info.extra.get("freefall_by") == "fit":  # judged by the fit: the net ends it
        end = max(end, int(d.info.extra.get("freefall_end", end)))
    if end - start < samples(ev.min_freefall_s, dt):
        raise TargetError(
            "flight_occluded", "too little free flight is seen after the release to fit it"
        )
    return start


def _flight_on_grid(
    state: np.ndarray, k: float, g: float, times: np.ndarray, f0: int, lo: int, hi: int
) -> np.ndarray:
    """The drag flight through ``state`` (p, v at grid index ``f0``) on the grid's own times
    ``times[lo:hi]`` [hi - lo, 6], traced back and forward from ``f0`` wherever it lies (a flight
    segment may start before the window's first index)."""
    first, last = min(lo, f0), max(hi - 1, f0)
    back = integrate_drag(state[None], np.array([k]), g, -np.diff(times[first : f0 + 1])[::-1])
    fwd = integrate_drag(state[None], np.array([k]), g, np.diff(times[f0 : last + 1]))
    flight = np.vstack([back[0, ::-1], fwd[0, 1:]])  # first .. last
    return flight[lo - first : hi - first]


def pivot_evidence(
    demos: list[DemoAnalysis],
    times: np.ndarray,
    po: np.ndarray,
    qo: np.ndarray,
    ev: EventsConfig,
    tg: TargetConfig,
    k_bounds: tuple[float, float],
) -> tuple[list[tuple[np.ndarray, np.ndarray]], int]:
    """One recording's evidence of the offset ``o`` (m, body frame) of the tracked point from
    the object's centre of mass, ``tracked = com + R(t) o``: each flight that turns by
    ``pivot_min_rotation_deg`` or more is fitted with and without the offset
    (:func:`mimic.flight.fit_drag_flight`, k free); those where the offset earns its three
    parameters (BIC) give an ``o`` each with its covariance. Returns those (o, covariance)
    pairs and the number of turning flights; :func:`combine_pivots` pools them."""
    offsets = []
    turning = 0
    for d in demos:
        if d.events is None:
            continue
        a, b = d.events.freefall
        ok = np.isfinite(po[a:b]).all(axis=1) & np.isfinite(qo[a:b]).all(axis=1)
        if ok.sum() < 6:
            continue
        tau = times[a:b][ok] - times[a]
        rot = Rotation.from_quat(qo[a:b][ok])
        turn = float(np.degrees(np.max((rot[0].inv() * rot).magnitude())))
        d.info.extra["flight_turn_deg"] = turn
        if turn < tg.pivot_min_rotation_deg:
            continue
        turning += 1
        try:
            fit = fit_drag_flight(tau, po[a:b][ok], gravity=ev.gravity, k_bounds=k_bounds,
                                  orientations=rot)  # fmt: skip
            blind = fit_drag_flight(tau, po[a:b][ok], gravity=ev.gravity, k_bounds=k_bounds)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if fit.offset is not None and _pivot_explains(blind.rms, fit.rms, int(ok.sum())):
            i = fit.names.index("ox")
            cov = fit.cov[i : i + 3, i : i + 3]
            if np.isfinite(cov).all():
                offsets.append((fit.offset, cov))
    return offsets, turning


def combine_pivots(
    offsets: list[tuple[np.ndarray, np.ndarray]], turning: int
) -> tuple[np.ndarray | None, int]:
    """The session's pivot offset from every flight's evidence (:func:`pivot_evidence`, over
    all the session's recordings), or None where the session shows none.

    A rigid body's pivot is one point of it for the whole session: the session's ``o`` is the
    flights' precision-weighted mean (throws beyond 3 robust deviations of the median left
    out), when most turning flights (and at least three) show one, its standard error from the
    scatter between throws is under half its length, and it is over 5 mm. Pooling keeps one
    throw's noise (which an offset always absorbs a little of) from moving its own target.
    Returns (o, the number of throws it rests on)."""
    if len(offsets) < max(3, turning / 2):  # most turning flights must show it
        return None, len(offsets)
    o = np.asarray([x for x, _ in offsets])
    # precision-weighted mean over the throws within 3 robust deviations of the median: a
    # throw whose flight barely shows the offset (short, slow to turn) weighs little
    med = np.median(o, axis=0)
    dev = 1.4826 * np.median(np.abs(o - med), axis=0) + 1e-4
    keep = np.all(np.abs(o - med) <= 3 * dev, axis=1)
    info = np.zeros((3, 3))
    acc = np.zeros(3)
    for (x, cov), use in zip(offsets, keep, strict=True):
        if use:
            w = np.linalg.pinv(cov + 1e-8 * np.eye(3))
            info += w
            acc += w @ x
    est = np.linalg.pinv(info) @ acc
    # its error: the scatter between throws (robust), not the fits' own, which ignore model error
    se = dev / np.sqrt(max(1, int(keep.sum())))
    length = float(np.linalg.norm(est))
    if length < 0.005 or float(np.linalg.norm(se)) > length / 2:
        return None, len(offsets)
    return est, len(offsets)


def centre_of_mass(po: np.ndarray, qo: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Positions [N, 3] of the centre of mass from the tracked point's ``po`` and orientations
    ``qo`` [N, 4] (NaN rows stay NaN): ``com = tracked - R(t) o``."""
    out = np.full_like(po, np.nan)
    ok = np.isfinite(po).all(axis=1) & np.isfinite(qo).all(axis=1)
    if ok.any():
        out[ok] = po[ok] - Rotation.from_quat(qo[ok]).apply(offset)
    return out


def _pivot_explains(rms_blind: float, rms_pivot: float, n: int) -> bool:
    """Whether the pivot model's three extra parameters earn their place (BIC over the 3n
    coordinates): a flight whose tracked point is its centre of mass fits no worse without."""
    if not (rms_pivot > 0 and rms_blind > 0):
        return False
    m = 3 * n
    return bool(m * np.log(rms_pivot**2 / rms_blind**2) + 3 * np.log(m) < 0)


def flight_uncertainty(
    d: DemoAnalysis,
    times: np.ndarray,
    po: np.ndarray,
    k: float,
    k_sigma: float | None,
    ev: EventsConfig,
    tg: TargetConfig,
) -> None:
    """What a user should look at to trust a throw's target, into ``d.info.extra``:
    ``target_sigma_m``, the target's standard error from the fit (residual noise and, where the
    throw's k was pooled from the session, k's spread ``k_sigma``), and
    ``flight_tail_error_m``, the RMS error of predicting the last third of the visible flight
    from a fit of its first two thirds (with the same k): a flight the drag model explains
    predicts itself to about the noise; a contact, a tumble or a mistimed segment does not."""
    assert d.events is not None
    tau, p, tau_min = flight_samples(d.events, times, po)
    ok = np.isfinite(p).all(axis=1)
    tau, p = tau[ok], p[ok]
    sigma = tail = float("nan")
    if len(tau) >= 4:
        try:
            fit = fit_drag_flight(tau, p, gravity=ev.gravity, drag_k=k)
            sigma = target_sigma_m(fit, tg.plane_z, drag_k_sigma=k_sigma or None, t_min=tau_min)
        except (ValueError, np.linalg.LinAlgError):
            pass
        tail = flight_tail_error_m(tau, p, gravity=ev.gravity, drag_k=k)
    d.info.extra["target_sigma_m"] = sigma if np.isfinite(sigma) else None
    d.info.extra["flight_tail_error_m"] = tail if np.isfinite(tail) else None


def flight_samples(
    e: Events, times: np.ndarray, po: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """Free-fall samples: times relative to the first one, positions, and release on that clock."""
    a, b = e.freefall
    return times[a:b] - times[a], po[a:b], e.release_time - float(times[a])

"""The clock of a recording: were stamps taken at exposure or at arrival, and the capture clock.

A mocap system exposes frame k at ``t0 + k T`` (camera period T). Drivers that stamp a message
when it *arrives* (``ros::Time::now()`` in the callback) add the network latency, its jitter and,
when the stream stalls, one stamp for a whole queue of frames: stamps then come in bursts a few
microseconds apart, and velocities differentiated from them are noise. Stamps taken at exposure
(Motive's Time column, C3D frames, drivers that copy the camera time) sit on the lattice.

:func:`analyse_clock` fits the camera lattice to the stamps of every body (robust, see
:func:`fit_lattice`) and classifies the clock; :func:`recover_capture_clock` replaces arrival
stamps by the capture times of their frames. The estimator:

1. period: the median gap between a body's consecutive stamps, refined by a least-squares line
   of stamp against frame index (steps 2-3, twice), so a camera clock that drifts against the
   recorder's (ppm) is followed;
2. frame index of every sample: ``k_i = i + D_i`` where ``D_i`` (frames lost before sample i) is
   the centred running median of ``(s_i - s_0) / T - i`` rounded: a dropout shifts it by one for
   good, a stall only for the burst it holds back (the median ignores it). Samples held back in
   a burst (the next arrives within a quarter period) are left out of that count and take the
   dropouts of the on-time sample that ends their burst; each step of ``D`` is then moved to
   the split that fits the levels on either side best (capped L1), one level at a time;
3. the line ``s = a + b k`` fitted to the samples whose residual is within 3 robust deviations
   (bursts and late frames excluded); the capture time of sample i is ``a + b k_i``, on one line
   shared by all bodies, so they stay aligned. ``a`` keeps the median latency (a constant offset
   of a few ms that no stamp can reveal).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.ndimage import median_filter

from mimic.recording.model import BodyTrack

#: Camera rates mocap systems run at; the nominal rate is the nearest within 2 %.
COMMON_RATES_HZ = (30, 50, 60, 90, 100, 120, 144, 150, 180, 200, 240, 250, 300, 360, 480, 500)
#: A gap shorter than this share of the period is a burst (two frames delivered at once).
BURST_FRACTION = 0.25
#: Arrival stamps are detected when at least this share of gaps are bursts ...
ARRIVAL_BURST_SHARE = 0.001
#: ... or the stamps scatter around the lattice by more than this share of the period (robust).
ARRIVAL_JITTER_FRACTION = 0.04


@dataclass
class ClockReport:
    """What the stamps of a recording say about its clock."""

    kind: str  # "exposure" (on the camera lattice), "arrival" (bursty), "irregular", "unknown"
    rate_hz: float | None  # camera rate fitted to the stamps (recorder's clock)
    nominal_rate_hz: float | None  # nearest common camera rate
    drift_ppm: float | None  # fitted rate against the nominal one, parts per million
    burst_share: float  # share of gaps shorter than a quarter period
    jitter_s: float | None  # robust scatter of the stamps around the lattice
    dropped_frames: int  # frames missing between the first and the last sample (all bodies)
    action: str = "stamps kept"  # what pre-processing did

    def describe(self) -> str:
        """One line for ``mimic inspect`` and the pre-processing summary."""
        if self.rate_hz is None:
            return f"clock {self.kind}: too few samples to fit a camera lattice ({self.action})"
        jit = f"{1e3 * self.jitter_s:.2f} ms" if self.jitter_s is not None else "n/a"
        return (
            f"clock {self.kind}: {self.rate_hz:.4f} Hz fitted (nominal {self.nominal_rate_hz:g} Hz,"
            f" {self.drift_ppm:+.0f} ppm), {100 * self.burst_share:.2f} % burst gaps, jitter {jit},"
            f" {self.dropped_frames} frames dropped; {self.action}"
        )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Lattice:
    """A fitted camera lattice: sample i of body j was exposed as frame ``frames[j][i]``."""

    a: float  # stamp of frame 0 (s, relative to ``t_ref``)
    b: float  # period (s)
    t_ref: float  # stamps are fitted relative to this (keeps epoch-sized stamps precise)
    frames: list[np.ndarray]
    residuals: list[np.ndarray]  # stamp minus lattice time (s), per body

    def capture_times(self, j: int) -> np.ndarray:
        return self.t_ref + self.a + self.b * self.frames[j]


def _frame_indices(s: np.ndarray, period: float, window: int) -> np.ndarray:
    """Step 2: frame index of every stamp (relative to the first), dropouts counted.

    A sample followed within a quarter period by the next is held back (a stall's burst, or
    a frame's bodies): only the last of a burst arrived on time, so the dropout count is found
    on the other samples and a held sample takes that of the sample that follows it."""
    n = len(s)
    held = np.r_[np.diff(s) < BURST_FRACTION * period, False]
    free = np.flatnonzero(~held)
    lost_free = _dropouts(s[free], free, period, window)
    lost = np.empty(n)
    lost[free] = lost_free
    nxt = np.searchsorted(free, np.arange(n))  # the first free sample at or after each one
    lost[held] = lost_free[nxt[held]]  # k = k_next - (samples between): the same dropouts
    return np.arange(n) + lost


def _dropouts(s: np.ndarray, index: np.ndarray, period: float, window: int) -> np.ndarray:
    """Frames dropped before each of the on-time samples ``s`` (sample numbers ``index``)."""
    n = len(s)
    d = (s - s[0]) / period - (index - index[0])
    # the first stamp's own latency must not decide the rounding: centre d on its typical phase
    d -= np.angle(np.mean(np.exp(2j * np.pi * d))) / (2 * np.pi)
    # the median ignores a stall's burst (late frames) but follows a dropout's lasting step
    lost = np.rint(median_filter(d, size=min(window, n | 1), mode="nearest"))
    lost = np.maximum.accumulate(np.maximum(lost, 0.0))  # frames are never un-dropped
    # the median places a step only roughly when the jitter is a sizeable share of the period:
    # move each step to the split that fits the levels on either side best
    # (L1, capped so that the late frames of a stall's burst favour neither level)
    steps = np.flatnonzero(np.diff(lost)) + 1
    half = window // 2
    for m, p in enumerate(steps):
        lo = max(steps[m - 1] if m else 0, p - half)
        hi = min(steps[m + 1] if m + 1 < len(steps) else n, p + half)
        l0, l_top = lost[p - 1], lost[p]
        # two dropouts closer than half the window read as one jump of two: place each level
        for level in np.arange(l0 + 1, l_top + 1):
            if hi - lo < 2:
                break
            seg = d[lo:hi]
            below = np.concatenate([[0.0], np.cumsum(np.minimum(np.abs(seg - (level - 1)), 0.6))])
            above = np.cumsum(np.minimum(np.abs(seg - level), 0.6)[::-1])[::-1]  # t.. at level
            j = lo + 1 + int(np.argmin(below[1:-1] + above[1:]))  # split strictly inside
            lost[lo:j] = level - 1
            lost[j:hi] = level
            lo = j
    return lost


def _assign_frames(
    stamps: list[np.ndarray], a: float, b: float, t_ref: float, window: int
) -> list[np.ndarray]:
    """Frame index of every stamp of every body on the lattice ``t_ref + a + b k``."""
    frames = []
    for s in stamps:
        if len(s) < 2:
            frames.append(np.rint((s - t_ref - a) / b))
            continue
        k = _frame_indices(s, b, window)
        # the first sample's frame on the common lattice (bodies start at different frames)
        k0 = np.median(np.rint((s - t_ref - a) / b - k))
        frames.append(k + k0)
    return frames


def _robust_line(k: np.ndarray, s: np.ndarray) -> tuple[float, float]:
    """Step 3: ``s = a + b k`` by least squares without the samples off by > 3 robust sigma."""
    keep = np.ones(len(k), dtype=bool)
    b, a = 0.0, 0.0
    for _ in range(3):
        b, a = np.polyfit(k[keep], s[keep], 1)
        r = s - (a + b * k)
        med = np.median(r[keep])
        mad = 1.4826 * np.median(np.abs(r[keep] - med))
        keep = np.abs(r - med) <= max(3 * mad, 1e-7)
        if keep.sum() < 3:
            break
    return float(a), float(b)


#: The camera period is first found on this many seconds of stamps (phase coherence).
PERIODOGRAM_S = 10.0


def _coherent_period(t: np.ndarray, lo: float, hi: float) -> float:
    """The period (s) between ``lo`` and ``hi`` (widened by 2 %) on which the stamps ``t`` are
    most coherent: ``|sum exp(2 pi i t / T)|`` is largest when T is the camera period, whatever
    latency, bursts or dropouts (a Rayleigh periodogram; searched on a grid finer than its peak,
    then refined by a bounded scalar minimization)."""
    from scipy.optimize import minimize_scalar

    if len(t) > 20000:  # a spread-out subset keeps the cost bounded; the peak width is kept
        t = t[np.linspace(0, len(t) - 1, 20000).astype(int)]
    span = float(t.max() - t.min()) if len(t) else 0.0
    f_lo, f_hi = 1.0 / (hi * 1.02), 1.0 / (lo * 0.98)
    if span <= 0:
        return lo
    df = 0.2 / span  # a fifth of the peak's width
    freqs = np.arange(f_lo, f_hi + df, df)
    power = np.empty(len(freqs))
    for i in range(0, len(freqs), 256):
        ph = np.exp(2j * np.pi * np.outer(freqs[i : i + 256], t))
        power[i : i + 256] = np.abs(ph.sum(axis=1))
    f1 = float(freqs[int(np.argmax(power))])
    res = minimize_scalar(
        lambda f: -abs(np.exp(2j * np.pi * f * t).sum()),
        bounds=(f1 - df, f1 + df),
        method="bounded",
        options={"xatol": 1e-4 * df},
    )
    return 1.0 / float(res.x)


def fit_lattice(stamps: list[np.ndarray]) -> Lattice | None:
    """Fit one camera lattice to the sorted stamps of several bodies (None: too few samples).

    The period is first found by phase coherence on the first ``PERIODOGRAM_S`` seconds, then
    the line fit triples its span until the whole recording is covered: each refit's period
    error, extrapolated over three times the span, stays far below half a frame.
    """
    usable = [s for s in stamps if len(s) >= 20]
    if not usable:
        return None
    gaps = np.concatenate([np.diff(s) for s in usable])
    gaps = gaps[gaps > 0]
    if not len(gaps) or not np.median(gaps) > 0:
        return None
    # first guess: the median gap (exact on exposure stamps, biased where latency jitter is a
    # sizeable share of the period) or the mean gap (off by the share of dropouts); then the
    # phase coherence of the first seconds' stamps picks the period (bursts and dropouts do not
    # move its peak)
    med = float(np.median(gaps))
    mean = float(np.median([(s[-1] - s[0]) / (len(s) - 1) for s in usable]))
    t_ref = float(min(s[0] for s in usable))
    t_end = float(max(s[-1] for s in usable)) - t_ref
    span = min(t_end, max(PERIODOGRAM_S, 400 * med))
    b = _coherent_period(
        np.concatenate([s[s - t_ref <= span] for s in usable]) - t_ref,
        min(med, mean),
        max(med, mean),
    )
    window = 4 * max(8, int(round(0.04 / b))) + 1  # wider than a stall's burst
    a = 0.0
    while True:  # each span three times the last: the period's error never slips a frame
        sub = [s[s - t_ref <= span] for s in stamps]
        frames = _assign_frames(sub, a, b, t_ref, window)
        a, b = _robust_line(np.concatenate(frames), np.concatenate(sub) - t_ref)
        if span >= t_end:
            break
        span *= 3
    frames = _assign_frames(stamps, a, b, t_ref, window)
    a, b = _robust_line(np.concatenate(frames), np.concatenate(stamps) - t_ref)
    residuals = [s - t_ref - (a + b * k) for s, k in zip(stamps, frames, strict=True)]
    return Lattice(a, b, t_ref, frames, residuals)


def _nominal(rate: float) -> float:
    best = min(COMMON_RATES_HZ, key=lambda r: abs(r - rate))
    return float(best) if abs(best - rate) <= 0.02 * best else float(rate)


def _clock_groups(stamps: list[np.ndarray]) -> list[list[int]]:
    """Bodies of one camera system share its period: group bodies whose median gaps agree
    within 2 % (a recording may mix devices, e.g. a 200 Hz odometry and 50 Hz mocap)."""
    groups: list[tuple[float, list[int]]] = []
    for j, s in enumerate(stamps):
        g = np.diff(s)
        g = g[g > 0]
        period = float(np.median(g)) if len(g) else np.nan
        for p, members in groups:
            if np.isfinite(period) and abs(period - p) <= 0.02 * p:
                members.append(j)
                break
        else:
            groups.append((period, [j]))
    return [m for _, m in groups]


def _report(stamps: list[np.ndarray], lat: Lattice | None) -> ClockReport:
    if lat is None:
        return ClockReport("unknown", None, None, None, 0.0, None, 0)
    period = lat.b
    gaps = np.concatenate([np.diff(s) for s in stamps if len(s) > 1])
    burst = float(np.mean(gaps < BURST_FRACTION * period)) if len(gaps) else 0.0
    r = np.concatenate(lat.residuals)
    jitter = float(1.4826 * np.median(np.abs(r - np.median(r))))
    # frames that overshoot half a period from their lattice point: the lattice does not hold
    off = float(np.mean(np.abs(r - np.median(r)) > 0.5 * period))
    rate = 1.0 / period
    nominal = _nominal(rate)
    drift = (rate / nominal - 1.0) * 1e6
    dropped = int(sum(int(k[-1] - k[0] + 1 - len(k)) for k in lat.frames if len(k)))
    if burst >= ARRIVAL_BURST_SHARE or jitter > max(ARRIVAL_JITTER_FRACTION * period, 3e-4):
        kind = "arrival" if off < 0.2 else "irregular"
    else:
        kind = "exposure"
    return ClockReport(kind, rate, nominal, drift, burst, jitter, dropped)


def analyse_clock(
    tracks: list[BodyTrack],
) -> tuple[ClockReport, list[tuple[list[int], Lattice | None, ClockReport]]]:
    """Classify the stamps of a recording's bodies and fit a camera lattice per clock (bodies
    of one camera system share one). Returns the report of the first body's clock (noting any
    further clocks) and, per clock, its body indices, lattice and report."""
    stamps = [np.sort(np.asarray(tr.times, dtype=np.float64)) for tr in tracks]
    stamps = [s[np.isfinite(s)] for s in stamps]
    fits = []
    for members in _clock_groups(stamps):
        sub = [stamps[j] for j in members]
        lat = fit_lattice(sub)
        fits.append((members, lat, _report(sub, lat)))
    main = fits[0][2] if fits else _report([], None)
    if len(fits) > 1:
        main.kind += f" (+{len(fits) - 1} other clocks)"
    return main, fits


def recover_capture_clock(
    tracks: dict[str, BodyTrack], mode: str = "auto"
) -> tuple[dict[str, BodyTrack], ClockReport]:
    """Tracks with their stamps replaced by capture times where the clock calls for it.

    ``mode``: "auto" replaces the stamps by the capture times of their frames when a camera
    lattice explains them (arrival stamps: the bursts and latency jitter go; exposure stamps:
    their timing jitter goes, which at throwing speed is a millimetre of position noise) and
    keeps irregular stamps; "capture" always snaps to the fitted lattice; "stamps" keeps them.
    """
    names = list(tracks)
    ordered = {}
    for n in names:  # stable sort: bursts of equal stamps keep their arrival order
        tr = tracks[n]
        order = np.argsort(tr.times, kind="stable")
        ordered[n] = tr if np.all(order == np.arange(len(order))) else _take(tr, order)
    report, fits = analyse_clock([ordered[n] for n in names])
    if mode == "stamps":
        report.action = "stamps kept (as configured)"
        return ordered, report
    out = dict(ordered)
    snapped = 0
    for members, lat, rep in fits:
        if lat is None or (mode == "auto" and rep.kind not in ("arrival", "exposure")):
            continue
        for i, j in enumerate(members):
            tr = ordered[names[j]]
            times = tr.times.copy()
            times[np.isfinite(times)] = lat.capture_times(i)
            out[names[j]] = _replace_times(tr, times)
            snapped += 1
    report.action = (
        "stamps replaced by the fitted capture clock"
        if snapped == len(names)
        else f"capture clock for {snapped} of {len(names)} bodies, stamps kept for the rest"
        if snapped
        else "stamps kept (no camera lattice fits them)"
    )
    return out, report


def _take(tr: BodyTrack, idx: np.ndarray) -> BodyTrack:
    return _replace_times(tr, tr.times[idx], tr.positions[idx], tr.orientations[idx])


def _replace_times(
    tr: BodyTrack,
    times: np.ndarray,
    positions: np.ndarray | None = None,
    orientations: np.ndarray | None = None,
) -> BodyTrack:
    return BodyTrack(
        name=tr.name,
        times=times,
        positions=tr.positions if positions is None else positions,
        orientations=tr.orientations if orientations is None else orientations,
        source=tr.source,
        format=tr.format,
        topic=tr.topic,
        msgtype=tr.msgtype,
    )

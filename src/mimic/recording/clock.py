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
   the split that fits the levels on either side best (capped L1), one level at a time (two
   levels may share a sample). Where frames were lost just before a burst, some may have been
   lost inside it: the burst's held samples are then placed where their positions fit their
   neighbours (:mod:`mimic.recording.held_frames`);
3. the line ``s = a + b k`` fitted to the samples whose residual is within 3 robust deviations
   (bursts and late frames excluded); the capture time of sample i is ``a + b k_i``, on one line
   shared by all bodies, so they stay aligned. ``a`` keeps the median latency (a constant offset
   of a few ms that no stamp can reveal).

Stamps that are ticks of a fine grid (a driver stamping each pose with the 10 ms tick where it
first appeared, ~25 poses a second: :func:`stamp_grid`) are no lattice: their clock is the
grid's, kept and moved half a step earlier with the quantisation as timing noise
(:func:`grid_ticks`, which a forward-filled grid's clock shares).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.ndimage import median_filter

from mimic.recording.held_frames import place_held_frames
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

    # "exposure" (on the camera lattice), "arrival" (bursty), "irregular", "grid" (ticks of a
    # fine grid, :func:`stamp_grid`), "filled" (a forward-filled grid's), "unknown"
    kind: str
    rate_hz: float | None  # camera rate fitted to the stamps (recorder's clock)
    nominal_rate_hz: float | None  # nearest common camera rate
    drift_ppm: float | None  # fitted rate against the nominal one, parts per million
    burst_share: float  # share of gaps shorter than a quarter period
    jitter_s: float | None  # robust scatter of the stamps around the lattice
    dropped_frames: int  # frames missing between the first and the last sample (all bodies)
    action: str = "stamps kept"  # what pre-processing did
    grid_step_s: float | None = None  # the grid the stamps are ticks of (grid, filled)

    def describe(self) -> str:
        """One line for ``mimic inspect`` and the pre-processing summary."""
        if self.kind.startswith("grid") and self.grid_step_s and self.rate_hz:
            return (
                f"clock {self.kind}: stamps on a {1e3 * self.grid_step_s:.3g} ms grid, "
                f"{self.rate_hz:.0f} Hz distinct poses: grid-stamped delivery, no camera lattice "
                f"({100 * self.burst_share:.2f} % burst gaps); {self.action}"
            )
        if self.rate_hz is None:
            return f"clock {self.kind}: too few samples to fit a camera lattice ({self.action})"
        if self.drift_ppm is None:  # no lattice: the rate is the mean frame spacing's
            jit = f", jitter {1e3 * self.jitter_s:.2f} ms" if self.jitter_s is not None else ""
            return (
                f"clock {self.kind}: no camera lattice fits the stamps (mean frame rate "
                f"{self.rate_hz:.1f} Hz, {100 * self.burst_share:.2f} % burst gaps{jit}); "
                f"{self.action}"
            )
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

    def capture_times(self, j: int, frames: np.ndarray | None = None) -> np.ndarray:
        """Capture times of body ``j``'s samples (or of the given ``frames``)."""
        return self.t_ref + self.a + self.b * (self.frames[j] if frames is None else frames)


def _held_frames(lat: Lattice, j: int, stamps: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Body ``j``'s frames with bursts next to a dropped frame placed by their positions
    (:func:`mimic.recording.held_frames.place_held_frames`)."""
    if len(stamps) < 2:
        return lat.frames[j]
    return place_held_frames(lat.frames[j], on_time(stamps, lat.b), positions)


def _frame_indices(s: np.ndarray, period: float, window: int) -> np.ndarray:
    """Step 2: frame index of every stamp (relative to the first), dropouts counted.

    A sample followed within a quarter period by the next is held back (a stall's burst, or
    a frame's bodies): only the last of a burst arrived on time, so the dropout count is found
    on the other samples and a held sample takes that of the sample that follows it."""
    n = len(s)
    held = ~on_time(s, period)
    free = np.flatnonzero(~held)
    lost_free = _dropouts(s[free], free, period, window)
    lost = np.empty(n)
    lost[free] = lost_free
    nxt = np.searchsorted(free, np.arange(n))  # the first free sample at or after each one
    lost[held] = lost_free[nxt[held]]  # k = k_next - (samples between): the same dropouts
    return np.arange(n) + lost


def on_time(s: np.ndarray, period: float) -> np.ndarray:
    """Which sorted stamps ``s`` arrived on time: the last of each burst (a sample followed within
    ``BURST_FRACTION`` of a period by the next was held back and stamped late)."""
    return np.r_[~(np.diff(s) < BURST_FRACTION * period), True]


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
        if l_top - l0 > 2 and hi - lo >= 2:
            # a tracking loss, not dropped frames: its step is at its gap, whole (level by
            # level, the capped cost is flat for the levels inside a long jump)
            j = lo + 1 + int(np.argmax(np.diff(s[lo:hi])))
            lost[lo:j] = l0
            lost[j:hi] = l_top
            continue
        # two dropouts closer than half the window read as one jump of two: place each level
        for level in np.arange(l0 + 1, l_top + 1):
            if hi - lo < 2:
                break
            seg = d[lo:hi]
            # each side's cost is the distance to its nearest level of the jump: a sample two
            # levels up is not indifferent to the first split (it belongs above it)
            to_below = np.abs(seg - np.clip(np.rint(seg), l0, level - 1))
            to_above = np.abs(seg - np.clip(np.rint(seg), level, l_top))
            below = np.concatenate([[0.0], np.cumsum(np.minimum(to_below, 0.6))])
            above = np.cumsum(np.minimum(to_above, 0.6)[::-1])[::-1]  # t.. at level or above
            # split strictly inside the window, or at its start where two levels may share a
            # sample (the level before, or the step before, was placed there)
            at_lo = int(level > l0 + 1 or (m > 0 and lo == steps[m - 1]))
            first = 1 - at_lo
            j = lo + first + int(np.argmin(below[first:-1] + above[first:]))
            lost[lo:j] = level - 1
            lost[j:hi] = level
            lo = j
    return lost


def _assign_frames(
    stamps: list[np.ndarray], a: float, b: float, t_ref: float, window: int
) -> list[np.ndarray]:
    """Frame index of every stamp of every body on the lattice ``t_ref + a + b k``.

    Each body's frames are counted from its first sample; where that first sample sits on the
    common lattice is the median offset of its on-time samples (held ones are stamped whole
    periods late), rounded about the phase that all bodies' on-time samples share (so a
    latency near half a period does not split the bodies onto neighbouring frames)."""
    local, offsets = [], []
    for s in stamps:
        k = _frame_indices(s, b, window) if len(s) >= 2 else np.zeros(len(s))
        on = on_time(s, b) if len(s) >= 2 else np.ones(len(s), dtype=bool)
        local.append(k)
        offsets.append(((s - t_ref - a) / b - k)[on])
    pooled = np.concatenate(offsets) if offsets else np.zeros(0)
    phase = np.angle(np.mean(np.exp(2j * np.pi * pooled))) / (2 * np.pi) if len(pooled) else 0.0
    return [
        k + (np.median(np.rint(off - phase)) if len(off) else 0.0)
        for k, off in zip(local, offsets, strict=True)
    ]


def _line_on_time(
    stamps: list[np.ndarray], frames: list[np.ndarray], period: float, t_ref: float
) -> tuple[float, float]:
    """The lattice line fitted to the on-time samples only: a burst's held samples were stamped
    one or more periods late, and as many as half the samples may be held."""
    on = [on_time(s, period) if len(s) > 1 else np.ones(len(s), bool) for s in stamps]
    k = np.concatenate([f[m] for f, m in zip(frames, on, strict=True)])
    t = np.concatenate([s[m] for s, m in zip(stamps, on, strict=True)]) - t_ref
    return _robust_line(k, t)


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


#: The camera period is found by phase coherence on this many seconds of stamps (then refined).
PERIODOGRAM_S = 10.0
#: The coarse periodogram looks at this many seconds: its peak is wide, so its grid is coarse.
COARSE_S = 1.0
#: At most this many stamps enter a periodogram (a spread-out subset: the peak's width depends
#: on the span, not the count, and the peak stands ~sqrt(count) above the noise floor).
PERIODOGRAM_MAX_STAMPS = 4000
#: Gaps longer than this (s) are tracking losses or cuts between windows, not frame spacing
#: (a driver's stall, whose frames arrive in the burst after it, lasts tens of ms).
LONG_GAP_S = 0.25
#: The camera period lies between this share of the typical gap (a third of frames dropped
#: would still be found) and the typical gap itself; its aliases T/2, T/3 ... lie below.
PERIOD_SEARCH_LOW = 0.55


def typical_gap(s: np.ndarray) -> float:
    """The mean spacing of frames in sorted stamps ``s``, whatever the burst share (s).

    Bursts put several frames a few microseconds apart and the next gap spans them all, so the
    *median* gap can be either (half the gaps are bursts when frames come in ones to threes);
    the *mean* over a stretch is the frame period times (1 + the share of frames dropped) either
    way, and a stall's gap is paid back by the burst after it. Gaps longer than ``LONG_GAP_S``
    (a lost body, a cut between windows) are left out. NaN with fewer than two stamps."""
    g = np.diff(s)
    g = g[np.isfinite(g) & (g >= 0) & (g <= LONG_GAP_S)]
    return float(g.mean()) if len(g) and g.sum() > 0 else float("nan")


def _rayleigh_power(t: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """``|sum exp(2 pi i f t)|`` for every frequency (chunked so memory stays bounded)."""
    power = np.empty(len(freqs))
    chunk = max(1, 2_000_000 // max(1, len(t)))
    for i in range(0, len(freqs), chunk):
        ph = np.exp(2j * np.pi * np.outer(freqs[i : i + chunk], t))
        power[i : i + chunk] = np.abs(ph.sum(axis=1))
    return power


def _spread_subset(t: np.ndarray, n: int) -> np.ndarray:
    return t if len(t) <= n else t[np.linspace(0, len(t) - 1, n).astype(int)]


def _coherent_period(t: np.ndarray, lo: float, hi: float) -> float:
    """The period (s) between ``lo`` and ``hi`` (widened by 2 %) on which the stamps ``t``
    (sorted, relative to the first) are most coherent: ``|sum exp(2 pi i t / T)|`` is largest
    when T is the camera period, whatever latency, bursts or dropouts (a Rayleigh periodogram).

    Coarse to fine, so the cost does not grow with the rate or the length: the first
    ``COARSE_S`` seconds on a grid finer than their (wide) peak, then the first
    ``PERIODOGRAM_S`` seconds around that peak, then a bounded scalar refinement."""
    from scipy.optimize import minimize_scalar

    f_lo, f_hi = 1.0 / (hi * 1.02), 1.0 / (lo * 0.98)
    if len(t) < 2 or not t[-1] > t[0]:
        return lo
    f_best, width = 0.5 * (f_lo + f_hi), f_hi - f_lo
    sub = t
    for span_s in (COARSE_S, PERIODOGRAM_S):
        sub = _spread_subset(t[t - t[0] <= span_s], PERIODOGRAM_MAX_STAMPS)
        span = float(sub[-1] - sub[0])
        if span <= 0:
            continue
        df = 0.2 / span  # a fifth of the peak's width
        a, b = max(f_lo, f_best - width / 2), min(f_hi, f_best + width / 2)
        freqs = np.arange(a, b + df, df)
        f_best = float(freqs[int(np.argmax(_rayleigh_power(sub, freqs)))])
        width = 4.0 / span  # the next stage searches two peak widths either side
        if span_s >= t[-1] - t[0]:
            break
    df = 0.2 / max(float(sub[-1] - sub[0]), 1e-9)
    res = minimize_scalar(
        lambda f: -abs(np.exp(2j * np.pi * f * sub).sum()),
        bounds=(f_best - df, f_best + df),
        method="bounded",
        options={"xatol": 1e-4 * df},
    )
    return 1.0 / float(res.x)


#: A lattice is fitted only when the on-time stamps scatter around it by less than this share of
#: a period (robust spread of their phases): beyond it, latency jitter (e.g. 1-4 ms of network
#: delay at 360 Hz) mixes neighbouring frames and no frame count holds. Uniform phases (no
#: lattice at all) spread 0.37 of a period.
MAX_LATTICE_JITTER = 0.3


def stamp_scatter(stamps: list[np.ndarray], period: float, window: int = 25) -> float | None:
    """Timing noise (s, robust rms) of stamps that fit no lattice: each body's on-time stamps,
    less ``period`` per sample (held samples count as frames), less their running median (which
    follows dropouts' steps and a slow drift). None with too few stamps."""
    res = []
    for s in stamps:
        if len(s) < 2 * window:
            continue
        on = np.flatnonzero(on_time(s, period))
        u = s[on] - period * on
        res.append(u - median_filter(u, size=window, mode="nearest"))
    if not res:
        return None
    r = np.concatenate(res)
    return float(1.4826 * np.median(np.abs(r - np.median(r))))


def lattice_jitter(stamps: list[np.ndarray], period: float, t_ref: float) -> float:
    """Timing scatter (s) of the on-time stamps around the best lattice of ``period`` on the
    first ``PERIODOGRAM_S`` seconds: the robust spread (1.4826 MAD) of their phases about the
    circular mean, so a few late frames (a stall) do not count. Stamps with no lattice at all
    have uniform phases, whose spread is 0.37 of a period."""
    on = [s[on_time(s, period)] for s in stamps if len(s) > 1]
    t = np.concatenate(on) - t_ref if on else np.zeros(0)
    t = (
        _spread_subset(t[t <= t.min() + PERIODOGRAM_S], 20 * PERIODOGRAM_MAX_STAMPS)
        if len(t)
        else t
    )
    if len(t) < 10:
        return float("inf")
    z = np.exp(2j * np.pi * t / period)
    phase = np.angle(z * np.conj(np.mean(z))) / (2 * np.pi)  # in [-0.5, 0.5) about the mean
    return float(period * 1.4826 * np.median(np.abs(phase)))


def fit_lattice(stamps: list[np.ndarray]) -> Lattice | None:
    """Fit one camera lattice to the sorted stamps of several bodies (None: too few samples).

    The period is first found by phase coherence (searched between ``PERIOD_SEARCH_LOW`` of the
    burst-proof typical gap and the typical gap, see :func:`typical_gap`), then the line fit
    triples its span until the whole recording is covered: each refit's period error,
    extrapolated over three times the span, stays far below half a frame.
    """
    usable = [s for s in stamps if len(s) >= 20]
    if not usable:
        return None
    typical = [typical_gap(s) for s in usable]
    typical = [g for g in typical if np.isfinite(g) and g > 0]
    if not typical:
        return None
    mean = float(np.median(typical))
    t_ref = float(min(s[0] for s in usable))
    t_end = float(max(s[-1] for s in usable)) - t_ref
    pooled = np.sort(np.concatenate(usable)) - t_ref
    b = _coherent_period(pooled, PERIOD_SEARCH_LOW * mean, mean)
    if lattice_jitter(usable, b, t_ref) > MAX_LATTICE_JITTER * b:
        return None  # the stamps scatter too far around any lattice to count frames on it
    window = 4 * max(8, int(round(0.04 / b))) + 1  # wider than a stall's burst
    a = 0.0
    span = min(t_end, max(PERIODOGRAM_S, 400 * b))
    while True:  # each span three times the last: the period's error never slips a frame
        sub = [s[s - t_ref <= span] for s in stamps]
        frames = _assign_frames(sub, a, b, t_ref, window)
        a, b = _line_on_time(sub, frames, b, t_ref)
        if span >= t_end:
            break
        span *= 3
    frames = _assign_frames(stamps, a, b, t_ref, window)
    a, b = _line_on_time(stamps, frames, b, t_ref)
    residuals = [s - t_ref - (a + b * k) for s, k in zip(stamps, frames, strict=True)]
    return Lattice(a, b, t_ref, frames, residuals)


#: Stamps are grid ticks when the grid's step is at most this share of their typical gap: a
#: lattice of that period would have lost over half its frames, below the lattice search's
#: ``PERIOD_SEARCH_LOW`` (its period is never searched there) ...
GRID_MAX_STEP = 0.4
#: ... and at least this share (finer grids are the stamps' own resolution, e.g. microseconds).
GRID_MIN_STEP = 0.01
#: A stamp lies on the grid when it is within this share of a step of a grid point ...
GRID_TOLERANCE = 1e-3
#: ... and this share of the stamps must (one odd message does not undo a grid).
GRID_ON_SHARE = 0.99
#: A lattice still explains quantised stamps when this share of its on-time stamps lie within
#: ``GRID_LATTICE_SLACK`` of a grid step of it: a lattice's times rounded to the grid are off by
#: at most half a step, while a lattice forced on grid ticks that no periodic clock made
#: scatters them over its whole period (longer than 1.375 steps: ``PERIOD_SEARCH_LOW`` of a
#: typical gap of at least 2.5 steps), leaving at most 1.2 / 1.375 = 87 % of them that close.
GRID_LATTICE_SHARE = 0.95
GRID_LATTICE_SLACK = 0.6
#: Candidate grid steps are the median gap over 1, 2, ... this many.
GRID_MAX_DIVISOR = 100


def _grid_share(t: np.ndarray, step: float, tol: float) -> float:
    """The share of the sorted stamps ``t`` (from 0) within ``tol`` of a grid of about ``step``.

    The grid's phase is the stamps' own (an odd first stamp does not move it) and its step is
    refined by a line of stamp against tick on spans that triple until they cover the stamps,
    so a step known only to the float resolution of one gap never slips a tick."""
    x = t / step
    a = step * np.angle(np.mean(np.exp(2j * np.pi * x[t <= 1000 * step]))) / (2 * np.pi)
    span = 1000 * step
    while True:
        m = t <= span
        k = np.rint((t[m] - a) / step)
        near = np.abs(t[m] - a - step * k) <= 0.25 * step
        if near.sum() >= 2 and np.ptp(k[near]) > 0:
            step, a = (float(v) for v in np.polyfit(k[near], t[m][near], 1))
        if span >= t[-1]:
            break
        span *= 3
    r = t - a - step * np.rint((t - a) / step)
    return float(np.mean(np.abs(r) <= tol))


def stamp_grid(stamps: list[np.ndarray]) -> float | None:
    """The step (s) of the fine grid the stamps of these bodies all lie on, or None.

    A driver that stamps each pose with the grid tick where it first appeared (e.g. a 10 ms
    grid, ``ceil(t / 0.01) * 0.01``) while publishing ~25 poses a second writes stamps whose
    remainders modulo the step are zero, and gaps of 10-50 ms: no camera lattice made them,
    and one fitted to them drops phantom frames. The step is the coarsest that
    ``GRID_ON_SHARE`` of the distinct stamps lie on (within ``GRID_TOLERANCE`` of a step, or
    the stamps' own float resolution), among the median gap over 1, 2, ... (a grid's gaps are
    all multiples of its step); it counts only between ``GRID_MIN_STEP`` and ``GRID_MAX_STEP``
    of the typical gap (a camera lattice's stamps lie on their own period, about one gap)."""
    usable = [s for s in stamps if len(s) >= 20]
    typical = [typical_gap(s) for s in usable]
    typical = [g for g in typical if np.isfinite(g) and g > 0]
    if not typical:
        return None
    gap = float(np.median(typical))
    u = np.unique(np.concatenate(usable))
    resolution = 8 * float(np.spacing(max(abs(u[0]), abs(u[-1]))))
    t = u - u[0]
    g = np.diff(t)
    g = g[(g > resolution) & (g <= LONG_GAP_S)]
    if len(g) < 20:
        return None
    base = float(np.median(g))
    head = t[: 20 * GRID_MAX_DIVISOR]  # candidates are tried on the first stamps, then all
    for n in range(1, GRID_MAX_DIVISOR + 1):
        step = base / n
        tol = max(GRID_TOLERANCE * step, resolution)
        if step < GRID_MIN_STEP * gap or tol > 0.05 * step:
            return None
        if _grid_share(head, step, tol) >= GRID_ON_SHARE and _grid_share(t, step, tol) >= (
            GRID_ON_SHARE
        ):
            return step if step <= GRID_MAX_STEP * gap else None
    return None


def _lattice_explains(stamps: list[np.ndarray], lat: Lattice | None, step: float) -> bool:
    """Whether the lattice ``lat`` explains stamps that lie on a grid of ``step``: its on-time
    stamps are the lattice's times rounded to the grid (``GRID_LATTICE_SHARE`` within
    ``GRID_LATTICE_SLACK`` of a step of it, about their median offset)."""
    if lat is None:
        return False
    on = [
        res[on_time(s, lat.b)] for s, res in zip(stamps, lat.residuals, strict=True) if len(s) > 1
    ]
    r = np.concatenate(on) if on else np.zeros(0)
    if not len(r):
        return False
    return bool(
        np.mean(np.abs(r - np.median(r)) <= GRID_LATTICE_SLACK * step) >= GRID_LATTICE_SHARE
    )


def grid_ticks(
    tracks: dict[str, BodyTrack], step: float, report: ClockReport, grid: str
) -> tuple[dict[str, BodyTrack], ClockReport]:
    """Stamps that are ticks of a grid of ``step`` (s), not camera times: each pose first
    appeared on the grid up to a step after it was taken, so the stamps are kept and moved half
    a step earlier, and their timing noise is the quantisation's, step/sqrt(12) (2.9 ms rms on
    a 10 ms grid). ``report`` gets the step, the noise and the action (``grid``: what grid,
    for the action's words). Forward-filled grids (:mod:`mimic.recording.stale`) and
    grid-stamped delivery (:func:`stamp_grid`) both come here."""
    out = {name: shift_times(tr, -0.5 * step) for name, tr in tracks.items()}
    noise = step / np.sqrt(12.0)
    report.grid_step_s = step
    report.jitter_s = noise
    report.action = (
        f"stamps of {grid} kept, moved half a step earlier (each pose first appeared up to "
        f"{1e3 * step:.0f} ms after it was taken; timing noise {1e3 * noise:.1f} ms rms)"
    )
    return out, report


def _grid_report(stamps: list[np.ndarray], step: float) -> ClockReport:
    """The report of a clock whose stamps are ticks of a grid of ``step``: the rate of the
    distinct poses (the typical gap's), no lattice, nothing dropped."""
    typical = [typical_gap(s) for s in stamps if len(s) >= 20]
    rate = 1.0 / float(np.median([g for g in typical if np.isfinite(g) and g > 0]))
    gaps = np.concatenate([np.diff(s) for s in stamps if len(s) > 1] or [np.zeros(0)])
    burst = float(np.mean(gaps < BURST_FRACTION * step)) if len(gaps) else 0.0
    return ClockReport("grid", rate, None, None, burst, step / np.sqrt(12.0), 0, grid_step_s=step)


def _nominal(rate: float) -> float:
    best = min(COMMON_RATES_HZ, key=lambda r: abs(r - rate))
    return float(best) if abs(best - rate) <= 0.02 * best else float(rate)


#: Bodies whose typical gaps agree within this share run on one clock.
CLOCK_GROUP_TOLERANCE = 0.05


def _clock_groups(stamps: list[np.ndarray]) -> list[list[int]]:
    """Bodies of one camera system share its period: group bodies whose typical gaps (burst-proof,
    :func:`typical_gap`) agree within ``CLOCK_GROUP_TOLERANCE`` (a recording may mix devices,
    e.g. a 200 Hz odometry and a 50 Hz mocap; the share of dropped frames, which differs
    between bodies, moves a typical gap by a few per cent at most)."""
    groups: list[tuple[float, list[int]]] = []
    for j, s in enumerate(stamps):
        period = typical_gap(s)
        for p, members in groups:
            if np.isfinite(period) and abs(period - p) <= CLOCK_GROUP_TOLERANCE * p:
                members.append(j)
                break
        else:
            groups.append((period, [j]))
    return [m for _, m in groups]


def _report(stamps: list[np.ndarray], lat: Lattice | None) -> ClockReport:
    gaps = np.concatenate([np.diff(s) for s in stamps if len(s) > 1] or [np.zeros(0)])
    if lat is None:
        typical = [typical_gap(s) for s in stamps if len(s) >= 20]
        typical = [g for g in typical if np.isfinite(g) and g > 0]
        if not typical:
            return ClockReport("unknown", None, None, None, 0.0, None, 0)
        period = float(np.median(typical))
        burst = float(np.mean(gaps < BURST_FRACTION * period)) if len(gaps) else 0.0
        rate = 1.0 / period
        jitter = stamp_scatter(stamps, period)
        return ClockReport("irregular", rate, _nominal(rate), None, burst, jitter, 0)
    period = lat.b
    burst = float(np.mean(gaps < BURST_FRACTION * period)) if len(gaps) else 0.0
    # timing scatter of the on-time samples (held samples are late by whole periods)
    r = np.concatenate(
        [
            res[on_time(s, period)]
            for s, res in zip(stamps, lat.residuals, strict=True)
            if len(s) > 1
        ]
        or [np.zeros(0)]
    )
    if not len(r):
        return ClockReport("unknown", None, None, None, burst, None, 0)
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
        rep = _report(sub, lat)
        step = stamp_grid(sub)
        if step is not None and not _lattice_explains(sub, lat, step):
            rep = _grid_report(sub, step)  # ticks of a fine grid, not a lattice's rounded times
        fits.append((members, lat, rep))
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
    keeps irregular stamps; stamps that are ticks of a fine grid (:func:`stamp_grid`) are kept
    and moved half a step earlier (:func:`grid_ticks`); "capture" always snaps to the fitted
    lattice (where one was fitted); "stamps" keeps them.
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
    snapped = spread = 0
    ticks: list[str] = []
    for members, lat, rep in fits:
        if rep.grid_step_s is not None and not (mode == "capture" and lat is not None):
            group = {names[j]: ordered[names[j]] for j in members}
            on_grid, _ = grid_ticks(group, rep.grid_step_s, rep, _grid_words(rep.grid_step_s))
            out.update(on_grid)
            ticks += [rep.action] * len(members)
        elif lat is not None and (mode == "capture" or rep.kind in ("arrival", "exposure")):
            for i, j in enumerate(members):
                tr = ordered[names[j]]
                times = tr.times.copy()
                ok = np.isfinite(times)
                times[ok] = lat.capture_times(i, _held_frames(lat, i, times[ok], tr.positions[ok]))
                out[names[j]] = _replace_times(tr, times)
                snapped += 1
        elif rep.rate_hz is not None and rep.burst_share > 0:
            for j in members:  # no lattice: at least undo the bursts
                tr = ordered[names[j]]
                times = tr.times.copy()
                ok = np.isfinite(times)
                times[ok] = deburst(times[ok], 1.0 / rep.rate_hz)
                out[names[j]] = _replace_times(tr, times)
                spread += 1
    kept = len(names) - snapped - spread - len(ticks)
    parts = []
    if ticks:
        parts.append(ticks[0] if len(ticks) == len(names) else f"{len(ticks)} bodies: {ticks[0]}")
    if snapped:
        parts.append(
            "stamps replaced by the fitted capture clock"
            if snapped == len(names)
            else f"capture clock for {snapped} of {len(names)} bodies"
        )
    if spread:
        parts.append(
            f"{'stamps' if spread == len(names) else f'{spread} bodies'}: no camera lattice fits"
            " them, so each burst's held samples were spaced one frame apart before the sample"
            " that ended it (the rest of the timing noise stays)"
        )
    if kept:
        parts.append(
            "stamps kept (no camera lattice fits them)"
            if kept == len(names)
            else f"stamps kept for {kept} bodies"
        )
    report.action = "; ".join(parts)
    return out, report


def _grid_words(step: float) -> str:
    return f"the {1e3 * step:.3g} ms grid"


def deburst(s: np.ndarray, period: float) -> np.ndarray:
    """Sorted stamps with each burst undone: a sample held back in a burst (the next arrives
    within ``BURST_FRACTION`` of a period) was captured a frame before the one after it, so
    held samples are placed ``period`` apart before the on-time sample that ends their burst
    (never before the sample preceding the burst). Used where no camera lattice fits: the
    on-time samples keep their stamps, latency jitter and all."""
    s = np.asarray(s, dtype=np.float64)
    if len(s) < 2:
        return s.copy()
    on = on_time(s, period)
    free = np.flatnonzero(on)
    nxt = free[np.searchsorted(free, np.arange(len(s)))]  # the on-time sample ending each burst
    out = s[nxt] - (nxt - np.arange(len(s))) * period
    # a held sample is never placed before the stamp of the on-time sample preceding its burst
    prev = np.maximum.accumulate(np.where(on, s, -np.inf))
    prev = np.r_[-np.inf, prev[:-1]]
    return np.where(on, s, np.maximum(out, prev + 1e-6 * period))


def shift_times(tr: BodyTrack, offset_s: float) -> BodyTrack:
    """``tr`` with every stamp moved by ``offset_s`` seconds."""
    return _replace_times(tr, np.asarray(tr.times, dtype=np.float64) + offset_s)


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

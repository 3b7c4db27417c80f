"""The events step of pre-processing (Eq. 10-15): one demonstration per segment, its motion
start, release, net passage and free fall, or the reason it is rejected."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from mimic.dataset import DemoInfo
from mimic.preprocess.analysis import DemoAnalysis
from mimic.preprocess.config import EventsConfig
from mimic.preprocess.events import (
    EventError,
    Events,
    find_freefall,
    find_motion_start,
    find_net_passed,
    find_release,
    local_quadratic_derivatives,
)
from mimic.preprocess.signals import samples
from mimic.preprocess.split import Segment, runs
from mimic.preprocess.stages import (
    RecordingGrid,
    Segmentation,
    contained,
    nanmedian_rows,
    reject,
)


def find_demos(
    rec: RecordingGrid, split: Segmentation, progress: Callable[[float], None] | None = None
) -> list[DemoAnalysis]:
    """A demonstration for every segment with a motion start (in a recording cut into windows,
    also one rejected for each without), its events found or its rejection reason given.
    ``progress`` is told the fraction done (0..0.5: this is the first half of the demos' work)."""
    demos: list[DemoAnalysis] = []
    cut = split.mode == "windows"
    stem = Path(rec.source).stem
    for seg in split.segments:
        demo_id = f"{stem}:{len(demos):03d}"
        found: list[DemoAnalysis | None] = []
        holder = _unstarted(rec, seg, demo_id)  # rejected in its place if the search fails
        search = partial(_demo_of, rec, seg, demo_id, cut)
        if not contained(holder, rec, "motion start", lambda: found.append(search())):  # noqa: B023
            demos.append(holder)
            continue
        demo = found[0]
        if demo is None:
            continue
        demos.append(demo)
        if not demo.info.ok:  # no motion start in a cut window
            continue
        contained(demo, rec, "events", partial(_events_or_reject, demo, rec))
        if progress:
            progress(0.5 * len(demos) / max(1, len(split.segments)))
    return demos


def _events_or_reject(demo: DemoAnalysis, rec: RecordingGrid) -> None:
    """``demo``'s events, or its rejection with the reason they could not be found."""
    try:
        _find_events(demo, rec)
    except EventError as exc:
        demo.signals = demo.signals or exc.signals
        reject(demo, exc.code, exc.detail, rec)


def _unstarted(rec: RecordingGrid, seg: Segment, demo_id: str) -> DemoAnalysis:
    """A demonstration of ``seg`` with no motion start yet (its rest's start in its place)."""
    info = DemoInfo(id=demo_id, source=rec.source, start_time=float(rec.times[seg.rest_start]))
    return DemoAnalysis(info=info, segment=seg, motion_start=seg.rest_start)


def _demo_of(rec: RecordingGrid, seg: Segment, demo_id: str, cut: bool) -> DemoAnalysis | None:
    """The demonstration of ``seg`` from its motion start; without one, None (a rest with no
    throw after it, e.g. the end of the session), or in a recording already cut (``cut``) a
    demonstration rejected with the reason."""
    times = rec.times
    try:
        ms = find_motion_start(rec.v, seg.rest_start, seg.end, rec.ev, rest_end=seg.rest_end,
                               cut=cut)  # fmt: skip
    except EventError as exc:
        if not cut:
            return None
        demo = _unstarted(rec, seg, demo_id)
        reject(demo, exc.code, exc.detail, rec)
        return demo
    info = DemoInfo(id=demo_id, source=rec.source, start_time=float(times[ms]))
    info.extra["rest_start"] = float(times[seg.rest_start])
    return DemoAnalysis(info=info, segment=seg, motion_start=ms)


def _find_events(demo: DemoAnalysis, rec: RecordingGrid) -> None:
    """Release (Eq. 13), net passage (Eq. 15), then free fall (Eq. 14) between them: the flight
    search ends ``after_net_s`` after the net passage, so whatever the net does to the object
    afterwards (catch, slide, drop) is never taken for flight. Raises EventError."""
    times, po, ev, dt = rec.times, rec.po, rec.ev, rec.dt
    seg, ms, info = demo.segment, demo.motion_start, demo.info
    assert ms is not None
    a, b = seg.rest_start, seg.end  # the event signals are segment-local (offset a)
    t_seg, pe_seg, po_seg = times[a:b], rec.pe[a:b], po[a:b]
    demo.signal_offset = a
    t_rel, sig = find_release(t_seg, pe_seg, po_seg, ms - a, b - a, dt, ev)
    demo.signals = sig
    info.release_time = t_rel
    info.extra["release_eq13_time"] = t_rel
    _check_seen_leaving(t_seg, po_seg, ms - a, t_rel, ev, dt)
    net_xyz = nanmedian_rows(rec.pn[a:b])
    if not np.isfinite(net_xyz).all():
        net_xyz = rec.net_all
    i_rel = int(np.searchsorted(times, t_rel - 1e-9))
    ni_loc, nt = find_net_passed(t_seg, po_seg, net_xyz, i_rel - a, b - a, ev)
    stop = min(b - a, ni_loc + samples(ev.after_net_s, dt))
    # the Eq. 13 release lags the true one by tens of ms: the search starts before it (held
    # samples fail the drag test anyway), which short flights before a catch need
    t_from = max(float(t_seg[ms - a]), t_rel - ev.freefall_lookback_s)
    # noise of the acceleration estimate: the object at rest in the holder (true a = 0)
    rest_acc = local_quadratic_derivatives(
        po[seg.rest_start : seg.rest_end], dt, 2 * samples(ev.derivative_s, dt) + 1
    )[1]
    rest_acc = rest_acc[np.isfinite(rest_acc).all(axis=1)]
    noise = float(np.median(np.linalg.norm(rest_acc, axis=1))) if len(rest_acc) else 0.0
    try:
        ff_loc, dev = find_freefall(t_seg, po_seg, t_from, stop, dt, ev, rec.k_bounds, noise)
        info.extra["freefall_by"] = "acceleration"
    except EventError:
        # noisy stamps (a forward fill, latency jitter) drown the acceleration test: the flight
        # is then what lies between the Eq. 13 release and the net, and the fit decides (its
        # gate follows the recording's noise; the release refinement extends it back)
        ff_loc = flight_between(t_seg, po_seg, t_from, ni_loc, dt, ev)
        dev = np.full(len(t_seg), np.nan)
        info.extra["freefall_by"] = "fit"
        info.extra["freefall_end"] = int(ff_loc[1] + a)  # the net: trimming may not keep it
    info.extra["freefall_stop"] = int(stop + a)  # where any flight search ends
    ff = (ff_loc[0] + a, ff_loc[1] + a)
    sig.update(freefall_deviation=dev)
    demo.events = Events(ms, t_rel, i_rel, ff, ni_loc + a, nt, sig, signal_offset=a)
    info.extra["net_passed_time"] = nt
    info.extra["freefall"] = [float(times[ff[0]]), float(times[ff[1] - 1])]


def _check_seen_leaving(
    t_seg: np.ndarray, po_seg: np.ndarray, ms: int, t_rel: float, ev: EventsConfig, dt: float
) -> None:
    """EventError ("flight_occluded") unless the object is tracked as it leaves the effector at
    the Eq. 13 release ``t_rel`` and after it (segment-local arrays, motion start ``ms``)."""
    # the object must be seen leaving the hand: untracked just before the distance grew, what
    # follows is whatever happened after the unseen flight (a catch, a drop), not a release
    i13 = int(np.searchsorted(t_seg, t_rel))
    before = po_seg[max(ms, i13 - samples(ev.leave_window_s, dt)) : i13 + 1]
    if len(before) and np.mean(~np.isfinite(before).all(axis=1)) > ev.leave_untracked_max:
        raise EventError(
            "flight_occluded", f"object not tracked as it leaves the effector (t={t_rel:.3f} s)"
        )
    # ... and seen after it: untracked from the release on, whatever is tracked before it (the
    # hand still carrying it) is no flight
    after = po_seg[i13 : i13 + samples(ev.leave_window_s, dt) + 1]
    if len(after) and np.mean(~np.isfinite(after).all(axis=1)) > 1.0 - ev.leave_untracked_max:
        raise EventError(
            "flight_occluded", f"object not tracked after it leaves the effector (t={t_rel:.3f} s)"
        )


def flight_between(
    times: np.ndarray, p_obj: np.ndarray, t_from: float, net_index: int, dt: float, ev: EventsConfig
) -> tuple[int, int]:
    """The tracked samples from ``t_from`` up to the net passage (half-open grid indices), as a
    free-fall segment for the fit to judge; EventError ("flight_occluded") when fewer than
    ``min_freefall_s`` of them are tracked."""
    i0 = int(np.searchsorted(times, t_from - 1e-9))
    i1 = max(i0, min(len(times), net_index + 1))
    ok = np.isfinite(p_obj[i0:i1]).all(axis=1)
    good = [(x, y) for x, y in runs(ok) if y - x >= samples(ev.min_freefall_s, dt)]
    if not good:
        raise EventError(
            "flight_occluded",
            f"no free-fall segment of {ev.min_freefall_s:.2f} s between release and net "
            f"({int(ok.sum()) * dt:.2f} s tracked)",
        )
    x, y = max(good, key=lambda r: r[1] - r[0])
    return i0 + x, i0 + y

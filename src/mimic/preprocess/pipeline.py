"""The whole pre-processing stage (paper Section 5.2): recordings in, a validated dataset out.

Per recording: the bodies' roles (``bodies``), the capture clock (``mimic.recording.clock``),
clean and resample every body (Eq. 8), split at the datum (Eq. 9), find each demonstration's
events (Eq. 10-15), fit its flight and target (Fig. 4, ``flight``), assemble its features
(Eq. 16). A demonstration that fails a step is kept in the list as ``rejected`` with a reason;
a file that cannot be read is reported and the other files are processed. What is found is
held in the dataclasses of ``analysis``; ``summary`` words it for the user.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mimic.dataset import FORMAT, DemoInfo, is_dataset_dir, write_dataset
from mimic.errors import ConfigError, DatasetError, MimicError, RecordingError
from mimic.io_utils import (
    DiskFullError,
    apply_umask,
    check_output_dir,
    disk_error,
    starts_as_mimic_json,
    temp_dir_beside,
    temp_prefix,
)
from mimic.preprocess.analysis import DemoAnalysis, PreprocessResult, RecordingAnalysis
from mimic.preprocess.assemble import assemble_features, split_train_val
from mimic.preprocess.bodies import ROLES, infer_roles, read_bodies
from mimic.preprocess.config import EventsConfig, SessionConfig, TargetConfig
from mimic.preprocess.events import (
    AXES,
    EventError,
    Events,
    effector_speed,
    find_freefall,
    find_motion_start,
    find_net_passed,
    find_release,
    local_quadratic_derivatives,
)
from mimic.preprocess.flight import (
    centre_of_mass,
    fit_free_flight,
    fit_targets,
    flight_uncertainty,
    grow_flight,
    refine_release,
    session_pivot,
)
from mimic.preprocess.resample import clean_track, resample_bodies
from mimic.preprocess.signals import samples
from mimic.preprocess.split import dwell_spots, runs, split_at_datum, split_windows
from mimic.preprocess.summary import (
    describe_file_summary,
    jsonable,
    no_demo_reason,
    trust_figures,
)
from mimic.preprocess.target import TargetError, drag_bounds, shrink_drag
from mimic.recording.clock import recover_capture_clock, shift_times
from mimic.recording.model import BodyTrack
from mimic.recording.stale import RepeatReport, drop_repeats

__all__ = [
    "DemoAnalysis",
    "PreprocessResult",
    "RecordingAnalysis",
    "analyse_recording",
    "describe_file_summary",
    "infer_roles",
    "preprocess",
    "read_bodies",
]

STEPS = ("read", "resample", "split", "events", "target", "assemble", "figures", "write")

#: Called with a description and the fraction of the work done (0..1).
ProgressFn = Callable[[str, float], None]


def _nanmedian_rows(x: np.ndarray) -> np.ndarray:
    ok = np.isfinite(x).all(axis=1)
    return np.median(x[ok], axis=0) if ok.any() else np.full(x.shape[1], np.nan)


def analyse_recording(
    tracks: dict[str, BodyTrack],
    config: SessionConfig,
    source: str,
    timings: dict[str, float] | None = None,
    progress: Callable[[float], None] | None = None,
) -> RecordingAnalysis:
    """Find, check and assemble every demonstration of one recording (role -> track)."""
    timings = timings if timings is not None else dict.fromkeys(STEPS, 0.0)
    ev, rs, sp, tg = config.events, config.resample, config.split, config.target
    clock = time.perf_counter()

    def lap(step: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[step] = timings.get(step, 0.0) + now - clock
        clock = now

    warnings: list[str] = []
    filled: dict[str, RepeatReport] = {}
    fresh = {}
    for role in ROLES:  # a forward fill's repeats are no observations: they go first
        fresh[role], rep = drop_repeats(tracks[role])
        if rep.filled:
            filled[role] = rep
            warnings.append(f"{source}: {tracks[role].name}: {rep.describe()}; repeats dropped")
    sorted_tracks = {}
    for role in ROLES:  # sorted, duplicates and lost poses marked; bursts kept for the clock
        sorted_tracks[role], w = clean_track(fresh[role], keep_bursts=rs.clock != "stamps")
        warnings += [f"{source}: {m}" for m in w]
        if not sorted_tracks[role].valid.any():
            raise RecordingError(source, f"the {role} body {tracks[role].name!r} is never tracked")
    _check_scale(sorted_tracks, source)
    if filled:  # grid ticks, not camera times: each pose first appeared up to a step late
        on_clock, clock_report = recover_capture_clock(sorted_tracks, "stamps")
        step = float(np.median([r.grid_step_s for r in filled.values()]))
        on_clock = {role: shift_times(tr, -0.5 * step) for role, tr in on_clock.items()}
        clock_report.kind = "filled"
        clock_report.rate_hz = clock_report.nominal_rate_hz = 1.0 / step  # the grid's
        clock_report.jitter_s = step / np.sqrt(12.0)
        clock_report.action = (
            f"stamps of a forward-filled {1 / step:.0f} Hz grid kept, moved half a step earlier "
            f"(each pose first appeared up to {1e3 * step:.0f} ms after it was taken; timing "
            f"noise {1e3 * step / np.sqrt(12):.1f} ms rms)"
        )
    else:
        on_clock, clock_report = recover_capture_clock(sorted_tracks, rs.clock)
    if clock_report.kind != "exposure":
        warnings.append(f"{source}: {clock_report.describe()}")
    # the stamps' own timing noise where they were kept (a lattice's capture times have none)
    timing_noise = 0.0 if "capture clock" in clock_report.action else clock_report.jitter_s or 0.0
    cleaned = {}
    for role in ROLES:
        cleaned[role], w = clean_track(on_clock[role])
        warnings += [f"{source}: {m}" for m in w]
    grid = resample_bodies(cleaned, rs.rate_hz, rs.method, rs.max_gap_s)
    lap("resample")
    dt = 1.0 / rs.rate_hz
    times = grid.times
    pe, po, pn = (grid.positions[r] for r in ROLES)
    v = effector_speed(pe, dt, ev)
    spots = dwell_spots(
        pe,
        v,
        dt,
        sp.dwell_s,
        max(ev.rest_speed_mps, sp.dwell_speed_mps),
        throw_speed=sp.dwell_throw_speed_mps,
        radius=sp.dwell_radius_m,
        follow_s=sp.dwell_follow_s,
        still_m=sp.dwell_still_m,
    )
    datum: tuple[float, float] | None
    if isinstance(sp.datum_xy, str):  # "auto"
        datum = spots[0].xy if spots and spots[0].throws else None
    else:
        datum = sp.datum_xy
    segments = split_at_datum(pe, dt, datum, sp.tolerance_xy_m, sp.dwell_s) if datum else []
    split_mode = sp.mode
    if split_mode != "datum":
        windows = split_windows(
            times, np.isfinite(pe).all(axis=1), sp.window_gap_s, sp.window_min_s
        )
        if split_mode == "auto":  # cut windows: no rest at a datum found, and short stretches
            short = bool(windows) and all(
                times[w.end - 1] - times[w.rest_start] <= sp.window_max_s for w in windows
            )
            found = bool(segments) or not isinstance(sp.datum_xy, str)
            split_mode = "windows" if short and not found else "datum"
        if split_mode == "windows":  # already cut: each tracked stretch is one demonstration
            datum, segments = None, windows
    net_all = _nanmedian_rows(pn)
    axis: str = ev.throw_axis
    if axis == "auto":
        axis = _throw_axis(datum, net_all)
        ev = ev.model_copy(update={"throw_axis": axis})
    stem = Path(source).stem
    k_bounds = drag_bounds(tg.terminal_speed_range_mps, ev.gravity)
    lap("split")

    demos: list[DemoAnalysis] = []
    cut = split_mode == "windows"
    for seg in segments:
        try:
            ms = find_motion_start(v, seg.rest_start, seg.end, ev, rest_end=seg.rest_end, cut=cut)
        except EventError as exc:
            if not cut:
                continue  # a rest with no throw after it (e.g. the end of the session): no demo
            info = DemoInfo(
                id=f"{stem}:{len(demos):03d}",
                source=source,
                start_time=float(times[seg.rest_start]),
            )
            demo = DemoAnalysis(info=info, segment=seg, motion_start=seg.rest_start)
            demos.append(demo)
            _reject(demo, exc.code, exc.detail, times, config)
            continue
        info = DemoInfo(id=f"{stem}:{len(demos):03d}", source=source, start_time=float(times[ms]))
        info.extra["rest_start"] = float(times[seg.rest_start])
        demo = DemoAnalysis(info=info, segment=seg, motion_start=ms)
        demos.append(demo)
        try:
            _find_events(demo, times, pe, po, pn, net_all, dt, ev, k_bounds)
        except EventError as exc:
            demo.signals = demo.signals or exc.signals
            _reject(demo, exc.code, exc.detail, times, config)
        if progress:
            progress(0.5 * len(demos) / max(1, len(segments)))
    lap("events")

    # flights: a free fit each (k within its physical bounds), the tail trimmed while the fit
    # leaves more than the gate (a contact the event search did not see), then the rejections
    pivot = None
    if tg.pivot == "auto":  # a tumbling object's tracked point circles its centre of mass
        pivot, n_pivot = session_pivot(demos, times, po, grid.orientations["object"], ev, tg,
                                       k_bounds)  # fmt: skip
        if pivot is not None:
            po = centre_of_mass(po, grid.orientations["object"], pivot)
            warnings.append(
                f"{source}: the object's tracked point is {100 * np.linalg.norm(pivot):.1f} cm "
                f"from its centre of mass (o = {np.round(pivot, 3).tolist()} m in its body frame, "
                f"from {n_pivot} tumbling flights): targets are where the centre of mass lands"
            )
    free: dict[int, tuple[np.ndarray, float, float]] = {}  # j -> (state, k, k_std)
    for j, d in enumerate(demos):
        if d.events is None:
            continue
        if d.info.extra.get("freefall_by") == "fit":  # the net began it: the fit says where it ends
            a, b = d.events.freefall
            b = grow_flight(times, po, a, b, d.info.extra["freefall_stop"], ev, tg, k_bounds,
                            timing_noise)  # fmt: skip
            d.events.freefall = (a, b)
            d.info.extra["freefall"] = [float(times[a]), float(times[b - 1])]
            d.info.extra["freefall_end"] = b
        try:
            free[j] = fit_free_flight(d, times, po, ev, tg, k_bounds, dt, timing_noise)
        except TargetError as exc:
            _reject(d, exc.code, exc.detail, times, config)
    # drag coefficient: given, or per throw shrunk toward the recording's estimate
    k_rec: float | None
    if tg.drag_k is not None:
        k_of = dict.fromkeys(free, float(tg.drag_k))
        k_rec, k_spread = float(tg.drag_k), 0.0
    elif free:
        idx = sorted(free)
        shrunk, k_s, k_spread = shrink_drag(
            np.array([free[j][1] for j in idx]), np.array([free[j][2] for j in idx]), k_bounds
        )
        k_of = {j: float(k) for j, k in zip(idx, shrunk, strict=True)}
        k_rec = k_s
        if k_s is None:
            warnings.append(f"{source}: no flight identifies the drag; each throw keeps its fit")
    else:
        k_of, k_rec, k_spread = {}, None, 0.0
    for j, d in enumerate(demos):
        if j not in free or d.events is None:
            continue
        d.info.extra["drag_k_free"] = free[j][1]
        errors = fit_targets(d, times, po, k_of[j], free[j][0], ev, tg)
        if tg.method not in errors and ev.refine_release == "flight" and "drag" in d.fits:
            try:
                try:
                    start = refine_release(d, times, grid, config, po)
                except TargetError:
                    # held samples may lead a segment searched from before the Eq. 13 release:
                    # once more from just after it (the conservative start), if flight is left
                    late = int(np.searchsorted(times, d.info.extra["release_eq13_time"]))
                    late += samples(ev.freefall_skip_s, dt)
                    if late <= d.events.freefall[0] or d.events.freefall[1] - late < samples(
                        ev.min_freefall_s, dt
                    ):
                        raise
                    d.events.freefall = (late, d.events.freefall[1])
                    d.info.extra["freefall"][0] = float(times[late])
                    errors = fit_targets(d, times, po, k_of[j], None, ev, tg)
                    if tg.method in errors:
                        raise errors[tg.method] from None
                    start = refine_release(d, times, grid, config, po)
            except TargetError as exc:
                if exc.code == "flight_occluded" and d.info.extra.get("release_method") == "flight":
                    # the acceleration test's run ended early (a noise hole): from the refined
                    # release on, the fit says how far the flight goes
                    d.info.extra["freefall_by"] = "fit"
                    d.info.extra["freefall_end"] = d.events.freefall[1]
                    errors.pop(tg.method, None)
                else:
                    errors[tg.method] = exc
            else:
                if start is not None and d.info.extra.get("freefall_by") != "fit":
                    # held samples led the segment: refit from the release
                    d.events.freefall = (start, d.events.freefall[1])
                    d.info.extra["freefall"][0] = float(times[start])
                    errors = fit_targets(d, times, po, k_of[j], None, ev, tg)
        if tg.method not in errors and d.info.extra.get("freefall_by") == "fit":
            errors = _settle_fit_flight(d, times, po, grid, config, k_of[j], k_bounds, timing_noise)
        d.info.extra.pop("freefall_stop", None)
        d.info.extra.pop("freefall_end", None)
        if tg.method in errors:
            err = errors[tg.method]
            _reject(d, err.code, err.detail, times, config)
            continue
        fit = d.fits[tg.method]
        d.info.target = fit.target.tolist()
        d.info.extra["fit_rms"] = fit.rms
        flight_uncertainty(d, times, po, k_of[j], _k_sigma(free[j][2], k_spread, tg), ev, tg)
        if fit.drag_k is not None:
            d.info.extra["drag_k"] = fit.drag_k
        if progress:
            progress(0.5 + 0.5 * (j + 1) / max(1, len(demos)))
    lap("target")

    for d in demos:
        if d.events is None or d.info.target is None:
            continue
        e = d.events
        try:
            feats, origin, release_step = assemble_features(
                times,
                pe,
                grid.orientations["effector"],
                e.motion_start,
                e.net_passed,
                e.release_time,
                np.asarray(d.info.target),
                rs.rate_hz,
            )
        except EventError as exc:
            _reject(d, exc.code, exc.detail, times, config)
            continue
        d.features = feats
        d.info.origin = origin.tolist()
        d.info.n_steps = len(feats)
        d.info.extra["release_step"] = release_step
        d.info.extra["target_relative"] = (np.asarray(d.info.target) - origin).tolist()
    for d in demos:
        for flag in d.info.extra.get("flags", []):
            warnings.append(f"{d.info.id}: {flag}")
    lap("assemble")
    return RecordingAnalysis(
        source,
        grid,
        v,
        net_all,
        demos,
        warnings,
        k_rec,
        datum_xy=datum,
        throw_axis=axis,
        clock=clock_report,
        spots=spots,
        drag_spread=k_spread,
        split_mode=split_mode,
        pivot_offset=None if pivot is None else pivot.tolist(),
    )


#: No mocap volume for a person throwing is larger than this (m): beyond it, the units are wrong.
MAX_WORKSPACE_M = 50.0


def _check_scale(tracks: dict[str, BodyTrack], source: str) -> None:
    """RecordingError when positions are not metres: a person's workspace spans metres, so a
    body spread over more than ``MAX_WORKSPACE_M`` (5-95 % range) is in mm or cm."""
    for role, tr in tracks.items():
        p = tr.positions[tr.valid]
        if len(p) < 2:
            continue
        span = float(np.max(np.percentile(p, 95, axis=0) - np.percentile(p, 5, axis=0)))
        if span > MAX_WORKSPACE_M:
            raise RecordingError(
                source,
                f"the {role} body {tr.name!r} moves over {span:.4g} m: positions look like "
                f"{'millimetres' if span > 1000 else 'centimetres'}, not "
                "metres (check the exporter's units, e.g. Motive's Length Units)",
            )


def _throw_axis(datum: tuple[float, float] | None, net: np.ndarray) -> str:
    """The world axis (x, -x, y, -y) closest to the direction from the datum to the net."""
    if datum is None or not np.isfinite(net[:2]).all():
        return "-x"
    d = net[:2] - np.asarray(datum)
    return max(("x", "-x", "y", "-y"), key=lambda a: float(AXES[a][:2] @ d))


def _find_events(
    demo: DemoAnalysis,
    times: np.ndarray,
    pe: np.ndarray,
    po: np.ndarray,
    pn: np.ndarray,
    net_all: np.ndarray,
    dt: float,
    ev: EventsConfig,
    k_bounds: tuple[float, float],
) -> None:
    """Release (Eq. 13), net passage (Eq. 15), then free fall (Eq. 14) between them: the flight
    search ends ``after_net_s`` after the net passage, so whatever the net does to the object
    afterwards (catch, slide, drop) is never taken for flight. Raises EventError."""
    seg, ms, info = demo.segment, demo.motion_start, demo.info
    assert ms is not None
    a, b = seg.rest_start, seg.end  # the event signals are segment-local (offset a)
    t_seg, pe_seg, po_seg = times[a:b], pe[a:b], po[a:b]
    demo.signal_offset = a
    t_rel, sig = find_release(t_seg, pe_seg, po_seg, ms - a, b - a, dt, ev)
    demo.signals = sig
    info.release_time = t_rel
    info.extra["release_eq13_time"] = t_rel
    # the object must be seen leaving the hand: untracked just before the distance grew, what
    # follows is whatever happened after the unseen flight (a catch, a drop), not a release
    i13 = int(np.searchsorted(t_seg, t_rel))
    before = po_seg[max(ms - a, i13 - samples(ev.leave_window_s, dt)) : i13 + 1]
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
    net_xyz = _nanmedian_rows(pn[a:b])
    if not np.isfinite(net_xyz).all():
        net_xyz = net_all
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
        ff_loc, dev = find_freefall(t_seg, po_seg, t_from, stop, dt, ev, k_bounds, noise)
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


def _settle_fit_flight(
    d: DemoAnalysis,
    times: np.ndarray,
    po: np.ndarray,
    grid: Any,
    config: SessionConfig,
    k: float,
    k_bounds: tuple[float, float],
    timing_noise: float,
) -> dict[str, TargetError]:
    """A flight found by the fit (no acceleration test) starts at the refined release: from
    there it is grown to where the fit stops predicting it, fitted, and the release refined
    again on the new fit, until the start no longer moves (at most three times). Returns the
    target fits' errors (``flight_occluded`` when too little flight is left)."""
    ev, tg = config.events, config.target
    dt = 1.0 / config.resample.rate_hz
    need = samples(ev.min_freefall_s, dt)
    stop = int(d.info.extra["freefall_stop"])
    e = d.events
    assert e is not None
    errors: dict[str, TargetError] = {}
    for _ in range(3):
        start = int(np.searchsorted(times, e.release_time + ev.freefall_skip_s - 1e-9))
        while start < stop and not np.isfinite(po[start]).all():
            start += 1
        end = grow_flight(times, po, start, min(stop, start + need), stop, ev, tg, k_bounds,
                          timing_noise)  # fmt: skip
        if end - start < need:
            return {tg.method: TargetError(
                "flight_occluded", "too little free flight is seen after the release to fit it"
            )}  # fmt: skip
        moved = (start, end) != e.freefall
        e.freefall = (start, end)
        d.info.extra["freefall"] = [float(times[start]), float(times[end - 1])]
        d.info.extra["freefall_end"] = end
        try:
            fit_free_flight(d, times, po, ev, tg, k_bounds, dt, timing_noise)
        except TargetError as exc:
            return {tg.method: exc}
        errors = fit_targets(d, times, po, k, None, ev, tg)
        if tg.method in errors or not moved:
            break
        try:
            refine_release(d, times, grid, config, po)
        except TargetError:
            break  # keep the release of the previous round
    return errors


def _k_sigma(k_std: float, spread: float, tg: TargetConfig) -> float | None:
    """Standard error of a throw's k after shrinkage toward the session's (given: exact): the
    posterior of its own fit (``k_std``) and the between-throw spread; None when k is given or
    the throw's own fit decides it alone."""
    if tg.drag_k is not None:
        return None
    if not np.isfinite(k_std):
        return spread or None
    if spread <= 0:
        return None  # pooled to the session's k, whose own error is far smaller than one throw's
    return float(1.0 / np.sqrt(1.0 / k_std**2 + 1.0 / spread**2))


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


def _reject(
    demo: DemoAnalysis, code: str, detail: str, times: np.ndarray, cfg: SessionConfig
) -> None:
    """Mark ``demo`` rejected. In the last segment of a file, a failure is blamed on the end of
    the recording ("cut_off") when the file ends less than ``events.max_throw_s`` after motion
    start (no release seen yet) or less than 1 s after the release (flight not seen to its end)."""
    seg = demo.segment
    if seg.last and demo.motion_start is not None:
        t_end = float(times[seg.end - 1])
        rel = demo.info.release_time
        left = t_end - (rel if rel is not None else float(times[demo.motion_start]))
        if left < (1.0 if rel is not None else cfg.events.max_throw_s):
            since = "release" if rel is not None else "motion start"
            detail = f"the recording ends {left:.2f} s after {since} ({code}: {detail})"
            code = "cut_off"
    demo.code = code
    demo.info.status = "rejected"
    demo.info.reason = f"{code}: {detail}"
    demo.info.extra["reason_code"] = code
    for key in ("freefall_stop", "freefall_end"):  # grid indices of the flight search only
        demo.info.extra.pop(key, None)
    demo.info.target = None
    demo.features = None


def preprocess(
    paths: Sequence[str | os.PathLike[str]],
    config: SessionConfig | None = None,
    out: str | os.PathLike[str] | None = None,
    val_fraction: float = 0.1,
    seed: int = 0,
    overwrite: bool = False,
    *,
    figures: bool = True,
    progress: ProgressFn | None = None,
) -> PreprocessResult:
    """Pre-process recordings into a dataset (written to ``out`` if given; atomic, never over an
    existing dataset unless ``overwrite``). Unreadable files and rejected demonstrations are
    reported in the result; a MimicError is raised only when no file could be read."""
    config = config or SessionConfig()
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out_path = Path(out) if out is not None else None
    if out_path is not None:  # never replace what is not a dataset, nor an input; check first
        check_output_dir(
            out_path,
            own=lambda p: is_dataset_dir(p) or starts_as_mimic_json(p / "dataset.json", FORMAT),
            kind="a mimic dataset",
            overwrite=overwrite,
            inputs=paths,
            error=DatasetError,
        )
    if not 0.0 <= val_fraction < 1.0:
        raise ConfigError(f"--val-fraction must be in [0, 1), not {val_fraction}")
    stems = Counter(Path(p).stem for p in paths)
    if any(c > 1 for c in stems.values()):
        same = ", ".join(s for s, c in stems.items() if c > 1)
        raise ConfigError(f"recordings share the file stem {same!r}: demo ids would clash")
    timings = dict.fromkeys(STEPS, 0.0)
    files: list[dict[str, Any]] = []
    analyses: list[RecordingAnalysis] = []
    warnings: list[str] = []
    fig_dir: Path | None = None
    if out_path is not None and figures:  # named so that the next run cleans a killed one's
        fig_dir = temp_dir_beside(out_path, "figures~")
    n = len(paths)
    try:
        for i, path in enumerate(paths):
            src = str(path)

            def report(frac: float, i: int = i, src: str = src) -> None:
                if progress:
                    progress(f"{Path(src).name}", (i + 0.1 + 0.8 * frac) / n)

            if progress:
                progress(f"reading {Path(src).name}", i / n)
            clock = time.perf_counter()
            try:
                tracks = read_bodies(src, config, warnings)
                timings["read"] += time.perf_counter() - clock
                rec = analyse_recording(tracks, config, src, timings, report)
            except MimicError as exc:
                files.append(
                    {"path": src, "status": "error", "reason": str(exc), "found": 0, "kept": 0}
                )
                continue
            analyses.append(rec)
            warnings += rec.warnings
            n_kept = sum(d.info.ok for d in rec.demos)
            files.append(
                {
                    "path": src,
                    "status": "ok",
                    "reason": "",
                    "found": len(rec.demos),
                    "kept": n_kept,
                    "drag_k": rec.drag_k,
                    "drag_spread": rec.drag_spread,
                    "datum_xy": rec.datum_xy,
                    "split": rec.split_mode,
                    "pivot_offset_m": rec.pivot_offset,
                    "clock": rec.clock.to_dict() if rec.clock else None,
                    "dwell_spots": [sp.describe() for sp in rec.spots[:5]],
                }
            )
            if fig_dir is not None:
                clock = time.perf_counter()
                from mimic.preprocess.figures import demo_figure

                for d in rec.demos:
                    try:
                        demo_figure(rec, d, config, fig_dir / f"{d.info.id.replace(':', '_')}.png")
                    except Exception as exc:  # a figure must never cost the dataset
                        warnings.append(f"{d.info.id}: figure not drawn ({exc})")
                timings["figures"] += time.perf_counter() - clock
        if not analyses:
            why = "; ".join(f["reason"] for f in files)
            raise RecordingError(
                ", ".join(str(p) for p in paths), f"no recording could be read ({why})"
            )

        demos = [d for rec in analyses for d in rec.demos]
        infos = [d.info for d in demos]
        kept = [d for d in demos if d.info.ok]
        if not kept:
            raise MimicError(
                "no demonstration kept: " + "; ".join(no_demo_reason(r, config) for r in analyses)
            )
        splits = split_train_val([d.info.id for d in kept], val_fraction, seed)
        for d in kept:
            d.info.split = splits[d.info.id]
        reasons = Counter(d.code for d in demos if not d.info.ok)
        summary: dict[str, Any] = {
            "found": len(demos),
            "kept": len(kept),
            "rejected": dict(sorted(reasons.items())),
            "train": sum(d.info.split == "train" for d in kept),
            "val": sum(d.info.split == "val" for d in kept),
            "flagged": sum(bool(d.info.extra.get("flags")) for d in kept),
            "trust": trust_figures([d.info.extra for d in kept]),
            "files": files,
            "warnings": warnings,
            "timings_s": timings,
        }
        dataset = None
        if out_path is not None:
            if fig_dir is not None:
                clock = time.perf_counter()
                from mimic.preprocess.figures import targets_figure

                targets_figure(analyses, config, fig_dir / "targets.png")
                timings["figures"] += time.perf_counter() - clock
            clock = time.perf_counter()
            out_path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(
                "w", suffix=".json", dir=out_path.parent, delete=False, prefix=temp_prefix(out_path)
            ) as fh:
                json.dump(jsonable(summary), fh, indent=2)
                summary_file = Path(fh.name)
            apply_umask(summary_file, 0o666)
            extra = {"summary.json": summary_file}
            if fig_dir is not None:
                extra["figures"] = fig_dir
            try:
                dataset = write_dataset(
                    out_path,
                    infos,
                    {d.info.id: d.features for d in kept if d.features is not None},
                    config.model_dump(mode="json"),
                    overwrite=overwrite,
                    extra_files=extra,
                    rate_hz=config.resample.rate_hz,
                )
            finally:
                summary_file.unlink(missing_ok=True)
            timings["write"] += time.perf_counter() - clock
        return PreprocessResult(dataset, infos, summary, analyses)
    except OSError as exc:  # a full disk in a figure or the summary: one line naming the dataset
        reason = disk_error(exc)
        if out_path is None or reason is None:
            raise
        raise DiskFullError(out_path, reason) from None
    finally:
        if fig_dir is not None and fig_dir.exists():
            shutil.rmtree(fig_dir, ignore_errors=True)

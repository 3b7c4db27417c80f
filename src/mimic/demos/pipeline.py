"""The whole pre-processing stage (paper Section 5.2): recordings in, a validated dataset out.

Per recording: clean and resample every body (Eq. 8), split at the datum (Eq. 9), find each
demonstration's events (Eq. 10-15), fit its flight and target (Fig. 4), assemble its features
(Eq. 16). A demonstration that fails a step is kept in the list as ``rejected`` with a reason;
a file that cannot be read is reported and the other files are processed.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.dataset import Dataset, DemoInfo, is_dataset_dir, write_dataset
from mimic.demos.assemble import assemble_features, split_train_val
from mimic.demos.config import EventsConfig, SessionConfig, TargetConfig
from mimic.demos.events import (
    AXES,
    EventError,
    Events,
    effector_speed,
    find_freefall,
    find_motion_start,
    find_net_passed,
    find_release,
    local_quadratic_derivatives,
    refine_release_flight,
)
from mimic.demos.resample import Grid, clean_track, resample_bodies
from mimic.demos.signals import samples
from mimic.demos.split import DwellSpot, Segment, dwell_spots, split_at_datum
from mimic.demos.target import (
    FlightFit,
    TargetError,
    drag_bounds,
    fit_drag_state,
    fit_flight,
    integrate_drag,
    shrink_drag,
)
from mimic.errors import ConfigError, DatasetError, MimicError, RecordingError
from mimic.io_utils import apply_umask, check_output_dir
from mimic.recording.clock import ClockReport, recover_capture_clock
from mimic.recording.model import BodyTrack

ROLES = ("effector", "object", "net")
#: Speed below which the effector counts as resting when the datum is searched (m/s).
DWELL_SPEED = 0.05
STEPS = ("read", "resample", "split", "events", "target", "assemble", "figures", "write")

#: Called with a description and the fraction of the work done (0..1).
ProgressFn = Callable[[str, float], None]


@dataclass
class DemoAnalysis:
    """Everything found about one demonstration (kept or rejected), for the dataset and figures."""

    info: DemoInfo
    segment: Segment
    code: str = "ok"
    events: Events | None = None
    motion_start: int | None = None
    fits: dict[str, FlightFit] = field(default_factory=dict)
    features: np.ndarray | None = None
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # segment-local, for figures
    signal_offset: int = 0


@dataclass
class RecordingAnalysis:
    """One recording's grid and demonstrations."""

    source: str
    grid: Grid
    speed: np.ndarray
    net_xyz: np.ndarray
    demos: list[DemoAnalysis]
    warnings: list[str]
    drag_coefficient: float | None  # the recording's estimate (1/m)
    datum_xy: tuple[float, float] | None = None  # the datum used (configured or found)
    throw_axis: str = "-x"  # the throw axis used (configured or found)
    clock: ClockReport | None = None
    spots: list[DwellSpot] = field(default_factory=list)
    drag_spread: float = 0.0  # between-throw standard deviation of k (1/m)


@dataclass
class PreprocessResult:
    """What ``preprocess`` returns: the written dataset (None without ``out``), every
    demonstration found (kept and rejected) and a summary (counts, reasons, files, timings)."""

    dataset: Dataset | None
    demos: list[DemoInfo]
    summary: dict[str, Any]
    analyses: list[RecordingAnalysis] = field(default_factory=list, repr=False)


def _name_candidates(name: str) -> list[str]:
    """``name`` and its path segments, so ``/mocap_node/Bottle/Odom`` matches a body ``Bottle``."""
    return [name] + [s for s in name.split("/") if s and s != name]


def read_bodies(
    path: str | os.PathLike[str], config: SessionConfig, notes: list[str] | None = None
) -> dict[str, BodyTrack]:
    """Read the effector, object and net tracks of one recording (role -> BodyTrack).

    The configured names are tried first; if one is missing, the file's bodies are matched by the
    names' path segments (a bag topic config then also reads the session's Motive CSV export);
    failing that, the roles are inferred from the motion (:func:`infer_roles`) and what was
    chosen is appended to ``notes``.
    """
    from mimic.recording import read_recording

    names = {role: getattr(config.bodies, role) for role in ROLES}
    try:
        rec = read_recording(path, bodies=list(names.values()), z_up=config.bodies.z_up)
        return {role: rec.bodies[n] for role, n in names.items()}
    except RecordingError as first:
        try:
            rec = read_recording(path, z_up=config.bodies.z_up)
        except RecordingError:
            raise first from None
        out = {}
        for role, n in names.items():
            hit = next((c for c in _name_candidates(n) if c in rec.bodies), None)
            if hit is None:
                break
            out[role] = rec.bodies[hit]
        else:
            return out
        roles = infer_roles(rec.bodies, config.events.gravity)
        if roles is None:
            raise RecordingError(
                path,
                f"{first.args[-1] if first.args else first}; the roles could not be inferred "
                "from the motion either: set [bodies] effector, object and net",
            ) from None
        if notes is not None:
            chosen = ", ".join(f"{role} = {roles[role]!r}" for role in ROLES)
            notes.append(
                f"{path}: configured bodies not found; inferred from the motion: {chosen} "
                "(set [bodies] to choose)"
            )
        return {role: rec.bodies[roles[role]] for role in ROLES}


def infer_roles(bodies: dict[str, BodyTrack], gravity: float = 9.81) -> dict[str, str] | None:
    """Which body plays which role, from how it moves (None when fewer than three bodies move
    or rest as needed): the net is the most static body (smallest spread of its positions),
    the object the one that falls freely most often (samples whose acceleration is within
    3 m/s^2 of gravity at a speed above 1 m/s), the effector the remaining body that stays
    closest to the object (median distance)."""
    stats = {}
    h = 0.04  # s: differences over this baseline are immune to stamp jitter and bursts
    for name, tr in bodies.items():
        ok = tr.valid
        if ok.sum() < 50:
            continue
        t, p = tr.times[ok], tr.positions[ok]
        spread = float(np.linalg.norm(np.std(p, axis=0)))
        grid = np.arange(t[0], t[-1], h)
        if len(grid) < 5:
            continue
        q = np.column_stack([np.interp(grid, t, p[:, i]) for i in range(3)])
        v = (q[2:] - q[:-2]) / (2 * h)
        acc = (q[2:] - 2 * q[1:-1] + q[:-2]) / h**2
        falling = np.linalg.norm(acc + [0.0, 0.0, gravity], axis=1) < 3.0
        sp = np.linalg.norm(v, axis=1)
        stats[name] = (spread, float(np.mean(falling & (sp > 1.0))), tr)
    if len(stats) < 3:
        return None
    net = min(stats, key=lambda n: stats[n][0])
    movers = [n for n in stats if n != net]
    obj = max(movers, key=lambda n: stats[n][1])
    rest = [n for n in movers if n != obj]
    to = stats[obj][2]

    def median_distance(n: str) -> float:
        tr = stats[n][2]
        ok = tr.valid
        p = np.column_stack(
            [np.interp(to.times, tr.times[ok], tr.positions[ok, i]) for i in range(3)]
        )
        d = np.linalg.norm(p - to.positions, axis=1)
        return float(np.nanmedian(d))

    eff = min(rest, key=median_distance)
    return {"effector": eff, "object": obj, "net": net}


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
    sorted_tracks = {}
    for role in ROLES:  # sorted, duplicates and lost poses marked; bursts kept for the clock
        sorted_tracks[role], w = clean_track(tracks[role], keep_bursts=rs.clock != "stamps")
        warnings += [f"{source}: {m}" for m in w]
        if not sorted_tracks[role].valid.any():
            raise RecordingError(source, f"the {role} body {tracks[role].name!r} is never tracked")
    _check_scale(sorted_tracks, source)
    on_clock, clock_report = recover_capture_clock(sorted_tracks, rs.clock)
    if clock_report.kind != "exposure":
        warnings.append(f"{source}: {clock_report.describe()}")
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
    spots = dwell_spots(pe, v, dt, sp.dwell_s, max(ev.rest_speed, DWELL_SPEED))
    datum: tuple[float, float] | None
    if sp.datum_xy == "auto":
        datum = spots[0].xy if spots and spots[0].throws else None
    else:
        datum = tuple(sp.datum_xy)  # type: ignore[assignment]
    segments = split_at_datum(pe, dt, datum, sp.tolerance_xy, sp.dwell_s) if datum else []
    net_all = _nanmedian_rows(pn)
    axis = ev.throw_axis
    if axis == "auto":
        axis = _throw_axis(datum, net_all)
        ev = ev.model_copy(update={"throw_axis": axis})
    stem = Path(source).stem
    k_bounds = drag_bounds(tg.terminal_speed_range, ev.gravity)
    lap("split")

    demos: list[DemoAnalysis] = []
    for seg in segments:
        try:
            ms = find_motion_start(v, seg.rest_start, seg.end, ev, rest_end=seg.rest_end)
        except EventError:
            continue  # a rest with no throw after it (e.g. the end of the session): no demo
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
    free: dict[int, tuple[np.ndarray, float, float]] = {}  # j -> (state, k, k_std)
    for j, d in enumerate(demos):
        if d.events is None:
            continue
        try:
            free[j] = _fit_free_flight(d, times, po, ev, tg, k_bounds, dt)
        except TargetError as exc:
            _reject(d, exc.code, exc.detail, times, config)
    # drag coefficient: given, or per throw shrunk toward the recording's estimate
    if tg.drag_coefficient is not None:
        k_of = dict.fromkeys(free, float(tg.drag_coefficient))
        k_rec, k_spread = float(tg.drag_coefficient), 0.0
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
        d.info.extra["drag_coefficient_free"] = free[j][1]
        errors = _fit_targets(d, times, po, k_of[j], free[j][0], ev, tg)
        if tg.method not in errors and ev.refine_release == "flight" and "drag" in d.fits:
            try:
                try:
                    start = _refine_release(d, times, grid, config)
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
                    errors = _fit_targets(d, times, po, k_of[j], None, ev, tg)
                    if tg.method in errors:
                        raise errors[tg.method] from None
                    start = _refine_release(d, times, grid, config)
            except TargetError as exc:
                errors[tg.method] = exc
            else:
                if start is not None:  # held samples led the segment: refit from the release
                    d.events.freefall = (start, d.events.freefall[1])
                    d.info.extra["freefall"][0] = float(times[start])
                    errors = _fit_targets(d, times, po, k_of[j], None, ev, tg)
        if tg.method in errors:
            exc = errors[tg.method]
            _reject(d, exc.code, exc.detail, times, config)
            continue
        fit = d.fits[tg.method]
        d.info.target = fit.target.tolist()
        d.info.extra["fit_rms"] = fit.rms
        if fit.drag_coefficient is not None:
            d.info.extra["drag_coefficient"] = fit.drag_coefficient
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
    before = po_seg[max(ms - a, i13 - samples(0.2, dt)) : i13 + 1]
    if len(before) and np.mean(~np.isfinite(before).all(axis=1)) > 0.3:
        raise EventError(
            "flight_occluded", f"object not tracked as it leaves the effector (t={t_rel:.3f} s)"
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
    ff_loc, dev = find_freefall(t_seg, po_seg, t_from, stop, dt, ev, k_bounds, noise)
    ff = (ff_loc[0] + a, ff_loc[1] + a)
    sig.update(freefall_deviation=dev)
    demo.events = Events(ms, t_rel, i_rel, ff, ni_loc + a, nt, sig, signal_offset=a)
    info.extra["net_passed_time"] = nt
    info.extra["freefall"] = [float(times[ff[0]]), float(times[ff[1] - 1])]


def _fit_free_flight(
    d: DemoAnalysis,
    times: np.ndarray,
    po: np.ndarray,
    ev: EventsConfig,
    tg: TargetConfig,
    k_bounds: tuple[float, float],
    dt: float,
) -> tuple[np.ndarray, float, float]:
    """Free drag fit (state, k, k's standard error) of a demonstration's free-fall samples.

    While the fit leaves an RMS residual above ``max_fit_rms`` the segment's end is cut back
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
    while rms > tg.max_fit_rms:
        cut = max(1, (b - a) // 10)
        if b - a - cut < need:
            raise TargetError(
                "bad_flight_fit",
                f"the free-fall samples are not a drag flight (fit rms {100 * rms:.1f} cm > "
                f"{100 * tg.max_fit_rms:.1f} cm over {(b - a) * dt:.2f} s)",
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
    return state, k, k_std


def _fit_targets(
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
    tau, p, tau_min = _flight_samples(d.events, times, po)
    errors: dict[str, TargetError] = {}
    for method in ("parabola", "drag"):
        try:
            d.fits[method] = fit_flight(
                method,
                tau,
                p,
                tg.plane_z,
                gravity=ev.gravity,
                drag_coefficient=k,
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


def _refine_release(
    d: DemoAnalysis, times: np.ndarray, grid: Grid, config: SessionConfig
) -> int | None:
    """Replace the Eq. 13 release time by the held/flying switch (events.refine_release_flight).

    Returns the grid index the free-fall segment must start from when the release falls after
    its first sample (held samples that passed the drag test at a low rate), else None."""
    e, fit = d.events, d.fits["drag"]
    assert e is not None and fit.state is not None and d.motion_start is not None
    dt = 1.0 / config.resample.rate_hz
    pe, qe, po = grid.positions["effector"], grid.orientations["effector"], grid.positions["object"]
    ms = d.motion_start
    rest = slice(max(0, ms - samples(0.5, dt)), ms + 1)
    ok = np.isfinite(pe[rest]).all(1) & np.isfinite(qe[rest]).all(1) & np.isfinite(po[rest]).all(1)
    if not ok.any():
        return None
    rot = Rotation.from_quat(qe[rest][ok])
    r_local = np.median(rot.inv().apply(po[rest][ok] - pe[rest][ok]), axis=0)
    d.info.extra["object_offset"] = r_local.tolist()  # object in the effector frame, held (m)
    f0 = e.freefall[0]
    lo = max(ms + 1, e.release_index - samples(0.25, dt))
    hi = min(len(times), f0 + samples(0.05 + config.events.freefall_lookback_s, dt))
    if hi - lo < 6:
        return None
    win = slice(lo, hi)
    att = np.full((hi - lo, 3), np.nan)
    good = np.isfinite(pe[win]).all(1) & np.isfinite(qe[win]).all(1)
    if good.any():
        att[good] = pe[win][good] + Rotation.from_quat(qe[win][good]).apply(r_local)
    k = np.array([fit.drag_coefficient or 0.0])
    g = config.events.gravity
    back = integrate_drag(fit.state[None], k, g, -dt, f0 - lo)[0, ::-1]  # lo .. f0
    fwd = integrate_drag(fit.state[None], k, g, dt, hi - 1 - f0)[0, 1:]  # f0+1 .. hi-1
    flight = np.vstack([back, fwd])
    t_r = refine_release_flight(times[win], att, flight[:, 3:], dt, config.events)
    ev = config.events
    flags = d.info.extra.setdefault("flags", [])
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
    if e.freefall[1] - start < samples(ev.min_freefall_s, dt):
        raise TargetError(
            "flight_occluded", "too little free flight is seen after the release to fit it"
        )
    return start


def _flight_samples(
    e: Events, times: np.ndarray, po: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """Free-fall samples: times relative to the first one, positions, and release on that clock."""
    a, b = e.freefall
    return times[a:b] - times[a], po[a:b], e.release_time - float(times[a])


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
            own=is_dataset_dir,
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
    if out_path is not None and figures:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        fig_dir = Path(tempfile.mkdtemp(prefix=f".{out_path.name}.figures.", dir=out_path.parent))
        apply_umask(fig_dir, 0o777)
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
            kept = sum(d.info.ok for d in rec.demos)
            files.append(
                {
                    "path": src,
                    "status": "ok",
                    "reason": "",
                    "found": len(rec.demos),
                    "kept": kept,
                    "drag_coefficient": rec.drag_coefficient,
                    "drag_spread": rec.drag_spread,
                    "datum_xy": rec.datum_xy,
                    "clock": rec.clock.to_dict() if rec.clock else None,
                    "dwell_spots": [sp.describe() for sp in rec.spots[:5]],
                }
            )
            if fig_dir is not None:
                clock = time.perf_counter()
                from mimic.demos.figures import demo_figure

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
                "no demonstration kept: " + "; ".join(_no_demo_reason(r, config) for r in analyses)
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
            "files": files,
            "warnings": warnings,
            "timings_s": timings,
        }
        dataset = None
        if out_path is not None:
            if fig_dir is not None:
                clock = time.perf_counter()
                from mimic.demos.figures import targets_figure

                targets_figure(analyses, config, fig_dir / "targets.png")
                timings["figures"] += time.perf_counter() - clock
            clock = time.perf_counter()
            out_path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(
                "w", suffix=".json", dir=out_path.parent, delete=False, prefix=f".{out_path.name}."
            ) as fh:
                json.dump(_jsonable(summary), fh, indent=2)
                summary_file = Path(fh.name)
            apply_umask(summary_file, 0o666)
            extra = {"summary.json": summary_file}
            if fig_dir is not None:
                extra["figures"] = fig_dir
            try:
                dataset = write_dataset(
                    out_path,
                    infos,
                    {d.info.id: d.features for d in kept},
                    config.model_dump(mode="json"),
                    overwrite=overwrite,
                    extra_files=extra,
                    rate_hz=config.resample.rate_hz,
                )
            finally:
                summary_file.unlink(missing_ok=True)
            timings["write"] += time.perf_counter() - clock
        return PreprocessResult(dataset, infos, summary, analyses)
    finally:
        if fig_dir is not None and fig_dir.exists():
            shutil.rmtree(fig_dir, ignore_errors=True)


def describe_file_summary(f: dict[str, Any]) -> str:
    """One line on what pre-processing found in a file: datum, clock, drag."""
    parts = []
    if f.get("datum_xy") is not None:
        parts.append(f"datum ({f['datum_xy'][0]:.2f}, {f['datum_xy'][1]:.2f}) m")
    if f.get("clock"):
        c = f["clock"]
        rate = f", {c['rate_hz']:.3f} Hz" if c.get("rate_hz") else ""
        parts.append(f"{c['kind']} stamps{rate} ({c['action']})")
    if f.get("drag_coefficient") is not None:
        parts.append(
            f"drag k {f['drag_coefficient']:.3f} 1/m, between throws +-{f['drag_spread']:.3f}"
        )
    return "; ".join(parts)


def _no_demo_reason(rec: RecordingAnalysis, config: SessionConfig) -> str:
    """Why a recording gave no demonstration: what it holds and which key to set."""
    spots = ", ".join(sp.describe() for sp in rec.spots[:4]) or "none"
    head = f"{rec.source}: dwell spots {spots}"
    if rec.datum_xy is None:
        return (
            f"{head}; no rest spot is followed by a throw: set [split] datum_xy = [x, y] (where "
            "the tool rests before each throw) or check [bodies] effector"
        )
    datum = f"({rec.datum_xy[0]:.2f}, {rec.datum_xy[1]:.2f})"
    if not rec.demos:
        return (
            f"{head}; no rest of {config.split.dwell_s:g} s at the datum {datum} is followed by a "
            "motion: set [split] datum_xy (or dwell_s, tolerance_xy)"
        )
    reasons = Counter(d.code for d in rec.demos)
    listed = ", ".join(f"{c} x{n}" for c, n in reasons.most_common())
    hint = {
        "no_release": "[bodies] object (is it the thrown body?) or [events] release_distance",
        "flight_occluded": "[events] freefall_accel_tol or min_freefall_s",
        "bad_flight_fit": "[target] max_fit_rms",
        "net_not_passed": "[bodies] net or [events] throw_axis",
        "no_plane_crossing": "[target] plane_z",
    }.get(reasons.most_common(1)[0][0], "the [events] thresholds")
    n = len(rec.demos)
    return f"{head}; {n} candidate throws at {datum}, all rejected ({listed}): check {hint}"


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj

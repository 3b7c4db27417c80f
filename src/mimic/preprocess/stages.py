"""The recording-level steps of pre-processing, each a function from typed values to typed values.

``pipeline.analyse_recording`` runs them in order: ``on_capture_clock`` (forward-fill repeats
dropped, tracks cleaned, units checked, the capture clock recovered), ``resample_bodies`` (Eq. 8,
in ``resample``), ``split_recording`` (Eq. 9: dwell spots, datum, segments or pre-cut windows,
the throw axis), then the per-demonstration steps of ``demo_events`` and ``demo_targets``, and
``assemble_demos`` (Eq. 16). What the later steps all read (the grid, the effector speed, the
net, the drag bounds, the session config with its throw axis resolved) travels as one
``RecordingGrid`` instead of a dozen arguments.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from mimic.errors import RecordingError
from mimic.preprocess.analysis import DemoAnalysis
from mimic.preprocess.assemble import assemble_features
from mimic.preprocess.bodies import ROLES
from mimic.preprocess.config import EventsConfig, SessionConfig, TargetConfig
from mimic.preprocess.events import AXES, EventError, effector_speed
from mimic.preprocess.resample import Grid, clean_track
from mimic.preprocess.split import DwellSpot, Segment, dwell_spots, split_at_datum, split_windows
from mimic.preprocess.target import drag_bounds
from mimic.recording.clock import ClockReport, grid_ticks, recover_capture_clock
from mimic.recording.model import BodyTrack
from mimic.recording.stale import RepeatReport, drop_fill_repeats

#: No mocap volume for a person throwing is larger than this (m): beyond it, the units are wrong.
MAX_WORKSPACE_M = 50.0


@dataclass
class Clocked:
    """The bodies (role -> track) cleaned and on the capture clock, ready to resample; the
    clock found, the stamps' own timing noise (s rms; 0 where a capture clock replaced them)
    and the warnings so far."""

    tracks: dict[str, BodyTrack]
    clock: ClockReport
    timing_noise: float
    warnings: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class RecordingGrid:
    """One recording on its uniform grid, with what every step after the split reads.

    ``config`` is the session config with ``events.throw_axis`` resolved (``ev`` and ``tg``
    its sections); ``pe``, ``po``, ``pn`` the effector, object and net positions [N, 3] (``po``
    the tracked point, or the object's centre of mass once ``demo_targets`` found the pivot);
    ``v`` the effector speed; ``net_all`` the net's median position; ``k_bounds`` the drag
    range (1/m) of the configured terminal speeds; ``timing_noise`` as in ``Clocked``;
    ``held_offset`` the session's held object offset (m, effector frame), for a demonstration
    that cannot measure its own; ``object_interval_s`` the object's typical interval between its
    own samples (s; the grid interpolates between them where it is longer than a step)."""

    source: str
    config: SessionConfig
    grid: Grid
    dt: float
    pe: np.ndarray
    po: np.ndarray
    pn: np.ndarray
    v: np.ndarray
    net_all: np.ndarray
    k_bounds: tuple[float, float]
    timing_noise: float
    held_offset: np.ndarray | None = None  # the session's held object offset, once pooled
    object_interval_s: float = 0.0  # the object's typical interval between its own samples

    @property
    def times(self) -> np.ndarray:
        """The grid's times (s, recording clock)."""
        return self.grid.times

    @property
    def ev(self) -> EventsConfig:
        """The events section, throw axis resolved."""
        return self.config.events

    @property
    def tg(self) -> TargetConfig:
        """The target section."""
        return self.config.target


@dataclass
class Segmentation:
    """How the recording was cut into demonstrations: the dwell spots, the datum (None when
    cut into windows or none found), the segments, ``mode`` ("datum" or "windows") and the
    throw axis used."""

    spots: list[DwellSpot]
    datum: tuple[float, float] | None
    segments: list[Segment]
    mode: str
    axis: str


def nanmedian_rows(x: np.ndarray) -> np.ndarray:
    """The median of the rows of ``x`` [N, D] that are finite (NaN where none is)."""
    ok = np.isfinite(x).all(axis=1)
    return np.median(x[ok], axis=0) if ok.any() else np.full(x.shape[1], np.nan)


def on_capture_clock(tracks: dict[str, BodyTrack], config: SessionConfig, source: str) -> Clocked:
    """Drop a forward fill's repeats (no observations), sort and clean every body, check the
    units, recover the capture clock, and clean again on it. RecordingError when a body is
    never tracked or positions are not metres."""
    rs = config.resample
    warnings: list[str] = []
    filled: dict[str, RepeatReport] = {}
    fresh = {}
    # a forward fill's repeats are no observations: they go first (a fill repeats every body at
    # once, so a still body's repeats where the others moved are observations, kept)
    dropped = drop_fill_repeats({role: tracks[role] for role in ROLES})
    for role in ROLES:
        fresh[role], rep = dropped[role]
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
    if filled:
        on_clock, clock_report = _filled_grid_clock(sorted_tracks, filled)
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
    return Clocked(cleaned, clock_report, timing_noise, warnings)


def _filled_grid_clock(
    tracks: dict[str, BodyTrack], filled: dict[str, RepeatReport]
) -> tuple[dict[str, BodyTrack], ClockReport]:
    """Grid ticks, not camera times: each pose first appeared up to a step late, so the stamps
    of a forward-filled grid are kept and moved half a step earlier (``grid_ticks``, as for
    stamps that are a fine grid's ticks without the fill)."""
    on_clock, clock_report = recover_capture_clock(tracks, "stamps")
    step = float(np.median([r.grid_step_s for r in filled.values()]))
    clock_report.kind = "filled"
    clock_report.rate_hz = clock_report.nominal_rate_hz = 1.0 / step  # the grid's
    return grid_ticks(on_clock, step, clock_report, f"a forward-filled {1 / step:.0f} Hz grid")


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


def typical_interval(track: BodyTrack) -> float:
    """The median interval (s) between a track's tracked samples (0 with fewer than two)."""
    t = np.asarray(track.times, dtype=np.float64)[np.asarray(track.valid, dtype=bool)]
    gaps = np.diff(t)
    gaps = gaps[gaps > 0]
    return float(np.median(gaps)) if len(gaps) else 0.0


def split_recording(
    grid: Grid, config: SessionConfig, source: str, timing_noise: float
) -> tuple[RecordingGrid, Segmentation]:
    """Eq. 9: the dwell spots, the datum (given, or the first spot thrown from), the segments
    between rests at it, or the tracked stretches of a recording already cut into windows; the
    throw axis (given, or from the datum toward the net). Returns the grid with what the later
    steps read and the segmentation."""
    ev, rs, sp = config.events, config.resample, config.split
    dt = 1.0 / rs.rate_hz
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
    datum, segments, mode = _windows_or_datum(grid.times, pe, config, datum, segments)
    net_all = nanmedian_rows(pn)
    axis: str = ev.throw_axis
    if axis == "auto":  # from the datum, or (cut windows: none) where the windows start
        axis = _throw_axis(datum if datum is not None else _start_xy(pe, segments), net_all)
        config = config.model_copy(update={"events": ev.model_copy(update={"throw_axis": axis})})
    k_bounds = drag_bounds(config.target.terminal_speed_range_mps, ev.gravity)
    rec = RecordingGrid(source, config, grid, dt, pe, po, pn, v, net_all, k_bounds, timing_noise)
    return rec, Segmentation(spots, datum, segments, mode, axis)


def _windows_or_datum(
    times: np.ndarray,
    pe: np.ndarray,
    config: SessionConfig,
    datum: tuple[float, float] | None,
    segments: list[Segment],
) -> tuple[tuple[float, float] | None, list[Segment], str]:
    """(datum, segments, mode) after ``split.mode``: "windows" (or "auto" finding no rest at a
    datum and only short tracked stretches) makes each tracked stretch one demonstration."""
    sp = config.split
    mode = sp.mode
    if mode != "datum":
        windows = split_windows(
            times, np.isfinite(pe).all(axis=1), sp.window_gap_s, sp.window_min_s
        )
        if mode == "auto":  # cut windows: no rest at a datum found, and short stretches
            short = bool(windows) and all(
                times[w.end - 1] - times[w.rest_start] <= sp.window_max_s for w in windows
            )
            found = bool(segments) or not isinstance(sp.datum_xy, str)
            mode = "windows" if short and not found else "datum"
        if mode == "windows":  # already cut: each tracked stretch is one demonstration
            datum, segments = None, windows
    return datum, segments, mode


def _start_xy(pe: np.ndarray, segments: list[Segment]) -> tuple[float, float] | None:
    """The median x, y of the effector where the segments start (None: none tracked there)."""
    starts = [pe[s.rest_start] for s in segments if np.isfinite(pe[s.rest_start]).all()]
    if not starts:
        return None
    m = np.median(starts, axis=0)
    return float(m[0]), float(m[1])


def _throw_axis(datum: tuple[float, float] | None, net: np.ndarray) -> str:
    """The world axis (x, -x, y, -y) closest to the direction from the datum to the net."""
    if datum is None or not np.isfinite(net[:2]).all():
        return "-x"
    d = net[:2] - np.asarray(datum)
    return max(("x", "-x", "y", "-y"), key=lambda a: float(AXES[a][:2] @ d))


def reject(demo: DemoAnalysis, code: str, detail: str, rec: RecordingGrid) -> None:
    """Mark ``demo`` rejected. In the last segment of a file, a failure is blamed on the end of
    the recording ("cut_off") when the file ends less than ``events.max_throw_s`` after motion
    start (no release seen yet) or less than 1 s after the release (flight not seen to its end)."""
    seg, times = demo.segment, rec.times
    if seg.last and demo.motion_start is not None:
        t_end = float(times[seg.end - 1])
        rel = demo.info.release_time
        left = t_end - (rel if rel is not None else float(times[demo.motion_start]))
        if left < (1.0 if rel is not None else rec.ev.max_throw_s):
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


def exception_line(exc: BaseException) -> str:
    """The first line of an exception's text (at most 200 characters), for a one-line reason."""
    return (str(exc).strip().splitlines() or [""])[0][:200]


def contained(
    demo: DemoAnalysis, rec: RecordingGrid, step: str, work: Callable[[], object]
) -> bool:
    """Run one demonstration's ``work`` so that an unexpected exception (a bug, an input no
    test foresaw) rejects only that demonstration, as ``internal_error`` with the exception's
    one-line text and where it was raised, and never costs the session. Returns whether
    ``work`` finished. Expected failures (EventError, TargetError) are the callers' to catch."""
    try:
        work()
    except Exception as exc:  # one demonstration's failure, expected or not, is local to it
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        first = exception_line(exc)
        where = f"{Path(frame.filename).name}:{frame.lineno} in {frame.name}"
        reject(demo, "internal_error", f"{step}: {type(exc).__name__}: {first} ({where})", rec)
        demo.events = None
        return False
    return True


def assemble_demos(rec: RecordingGrid, demos: list[DemoAnalysis]) -> list[str]:
    """Eq. 16: the feature rows of every demonstration with a target (rejected when they
    cannot be assembled); returns the warnings of the kept ones' flags."""
    for d in demos:
        if d.events is None or d.info.target is None:
            continue
        contained(d, rec, "features", partial(_assemble_one, d, rec))
    return [f"{d.info.id}: {flag}" for d in demos for flag in d.info.extra.get("flags", [])]


def _assemble_one(d: DemoAnalysis, rec: RecordingGrid) -> None:
    """Eq. 16 for one demonstration with a target: its features, origin and release step, or
    its rejection when they cannot be assembled."""
    e = d.events
    assert e is not None and d.info.target is not None
    try:
        feats, origin, release_step = assemble_features(
            rec.times,
            rec.pe,
            rec.grid.orientations["effector"],
            e.motion_start,
            e.net_passed,
            e.release_time,
            np.asarray(d.info.target),
            rec.config.resample.rate_hz,
        )
    except EventError as exc:
        reject(d, exc.code, exc.detail, rec)
        return
    d.features = feats
    d.info.origin = origin.tolist()
    d.info.n_steps = len(feats)
    d.info.extra["release_step"] = release_step
    d.info.extra["target_relative"] = (np.asarray(d.info.target) - origin).tolist()

"""The target step of pre-processing (Fig. 4): each demonstration's flight fitted and its target
found, the drag pooled over the recording, or the reason it is rejected.

Flights: a free fit each (k within its physical bounds), the tail trimmed while the fit leaves
more than the gate (a contact the event search did not see), then the rejections; the drag
given, or per throw shrunk toward the recording's estimate; each target fitted with its k, the
release refined on the flight where configured, and its uncertainty recorded.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.preprocess.analysis import DemoAnalysis
from mimic.preprocess.config import TargetConfig
from mimic.preprocess.flight import (
    centre_of_mass,
    combine_pivots,
    fit_free_flight,
    fit_targets,
    flight_uncertainty,
    grow_flight,
    held_offset,
    pivot_evidence,
    refine_release,
)
from mimic.preprocess.signals import samples
from mimic.preprocess.stages import RecordingGrid, contained, reject
from mimic.preprocess.target import TargetError, shrink_drag

#: A free flight fit: (state [6], k, k's standard error), as ``fit_free_flight`` returns it.
FreeFit = tuple[np.ndarray, float, float]


@dataclass
class DragPool:
    """The drag of each throw (demo index -> k, 1/m), the recording's estimate (None where no
    flight identifies it) and the between-throw spread (standard deviation, 1/m)."""

    k_of: dict[int, float]
    k_rec: float | None
    spread: float
    warnings: list[str] = field(default_factory=list)


@dataclass
class Flights:
    """What the target step found for the recording: its drag estimate and spread, the pivot
    offset of a tumbling object (m, body frame; None if not found or not searched) and the
    warnings it gave."""

    drag_k: float | None
    drag_spread: float
    pivot_offset: list[float] | None
    warnings: list[str]


@dataclass
class FlightStage:
    """One recording between its events and its targets: the grid to fit on (the object's
    centre of mass where the session's pivot was found), its demonstrations and their free
    fits (demo index -> fit)."""

    rec: RecordingGrid
    demos: list[DemoAnalysis]
    free: dict[int, FreeFit]


@dataclass
class SessionFlights:
    """What the recordings of one session share for their flights: the pivot offset of a
    tumbling object (m, body frame; None if not found or not searched) and how many flights it
    rests on, and the held object's offset in the effector frame (m; the median over the
    demonstrations that measured theirs), used where a demonstration cannot measure its own."""

    pivot: np.ndarray | None = None
    n_pivot: int = 0
    held_offset: np.ndarray | None = None


def fit_flights(
    rec: RecordingGrid, demos: list[DemoAnalysis], progress: Callable[[float], None] | None = None
) -> Flights:
    """Fit every demonstration's flight and target of one recording on its own (rejecting
    those that fail); ``progress`` is told the fraction done (0.5..1, the second half of the
    demos' work). ``preprocess`` runs the same phases over all its files at once, so that the
    files of one session share their drag, pivot and held offset."""
    share = share_session([rec], [demos])
    stage = free_flights(rec, demos, share)
    (pool,) = pool_drag([stage])
    return target_flights(stage, pool, share, progress)


def share_session(recs: list[RecordingGrid], demos: list[list[DemoAnalysis]]) -> SessionFlights:
    """The session's pivot offset (``target.pivot = "auto"``: from the tumbling flights of all
    its recordings) and held offset (from every demonstration's rest)."""
    share = SessionFlights()
    held = [h for rec, ds in zip(recs, demos, strict=True) for d in ds
            if (h := held_offset(d, rec.grid, rec.config)) is not None]  # fmt: skip
    if held:
        share.held_offset = np.median(np.asarray(held), axis=0)
    if not recs or recs[0].tg.pivot != "auto":
        return share
    offsets: list[tuple[np.ndarray, np.ndarray]] = []
    turning = 0
    for rec, ds in zip(recs, demos, strict=True):
        qo = rec.grid.orientations["object"]
        o, n = pivot_evidence(ds, rec.times, rec.po, qo, rec.ev, rec.tg, rec.k_bounds)
        offsets += o
        turning += n
    share.pivot, share.n_pivot = combine_pivots(offsets, turning)
    return share


def free_flights(
    rec: RecordingGrid, demos: list[DemoAnalysis], share: SessionFlights
) -> FlightStage:
    """The recording on the object's centre of mass (where the session has a pivot), and the
    free fit of each of its demonstrations with events."""
    if share.pivot is not None:
        qo = rec.grid.orientations["object"]
        rec = replace(rec, po=centre_of_mass(rec.po, qo, share.pivot))
    return FlightStage(rec, demos, _free_flights(rec, demos))


def pool_drag(stages: list[FlightStage]) -> list[DragPool]:
    """The drag of each throw of every recording (one pool per stage): given, or its free fit's
    shrunk toward the session's estimate over all the recordings (``target.shrink_drag``)."""
    keys = [(i, j) for i, st in enumerate(stages) for j in sorted(st.free)]
    if not stages:
        return []
    tg, rec = stages[0].rec.tg, stages[0].rec
    if tg.drag_k is not None:
        k = float(tg.drag_k)
        return [DragPool(dict.fromkeys(st.free, k), k, 0.0) for st in stages]
    if not keys:
        return [DragPool({}, None, 0.0) for _ in stages]
    fits = [stages[i].free[j] for i, j in keys]
    shrunk, k_s, k_spread = shrink_drag(
        np.array([f[1] for f in fits]), np.array([f[2] for f in fits]), rec.k_bounds
    )
    pools = [DragPool({}, k_s, k_spread) for _ in stages]
    for (i, j), k in zip(keys, shrunk, strict=True):
        pools[i].k_of[j] = float(k)
    if k_s is None:
        where = rec.source if len(stages) == 1 else f"{len(stages)} recordings"
        pools[0].warnings.append(
            f"{where}: no flight identifies the drag; each throw keeps its fit"
        )
    return pools


def target_flights(
    stage: FlightStage,
    pool: DragPool,
    share: SessionFlights,
    progress: Callable[[float], None] | None = None,
) -> Flights:
    """Each demonstration's target with its pooled drag (rejecting those that fail)."""
    rec, demos, free = stage.rec, stage.demos, stage.free
    if share.held_offset is not None:
        rec = replace(rec, held_offset=share.held_offset)
    for j, d in enumerate(demos):
        if j not in free or d.events is None:
            continue
        target = partial(_target_demo, d, rec, pool.k_of[j], free[j], pool.spread)
        contained(d, rec, "target", target)
        if progress:
            progress(0.5 + 0.5 * (j + 1) / max(1, len(demos)))
    warnings = list(pool.warnings)
    if share.pivot is not None:
        warnings.append(
            f"{rec.source}: the object's tracked point is "
            f"{100 * np.linalg.norm(share.pivot):.1f} cm from its centre of mass (o = "
            f"{np.round(share.pivot, 3).tolist()} m in its body frame, from {share.n_pivot} "
            "tumbling flights): targets are where the centre of mass lands"
        )
    return Flights(
        pool.k_rec,
        pool.spread,
        None if share.pivot is None else share.pivot.tolist(),
        warnings,
    )


def _free_flights(rec: RecordingGrid, demos: list[DemoAnalysis]) -> dict[int, FreeFit]:
    """The free fit (k within its bounds) of every demonstration with events (demo index ->
    fit); a flight the net began (found by the fit) is first grown to where the fit says it
    ends. A demonstration whose fit fails is rejected."""
    free: dict[int, FreeFit] = {}
    for j, d in enumerate(demos):
        if d.events is None:
            continue
        contained(d, rec, "flight fit", partial(_free_flight, d, j, rec, free))
    return free


def _free_flight(d: DemoAnalysis, j: int, rec: RecordingGrid, free: dict[int, FreeFit]) -> None:
    """``d``'s free fit into ``free[j]`` (a flight the net began grown first to where the fit
    says it ends), or its rejection."""
    times, po, ev, tg = rec.times, rec.po, rec.ev, rec.tg
    assert d.events is not None
    if d.info.extra.get("freefall_by") == "fit":  # the net began it: the fit says where it ends
        a, b = d.events.freefall
        b = grow_flight(times, po, a, b, d.info.extra["freefall_stop"], ev, tg, rec.k_bounds,
                        rec.timing_noise)  # fmt: skip
        d.events.freefall = (a, b)
        d.info.extra["freefall"] = [float(times[a]), float(times[b - 1])]
        d.info.extra["freefall_end"] = b
    elif d.events.freefall[1] < d.events.net_passed:
        # the acceleration test ended the flight before the net: at a low sample rate (a
        # forward fill, ~25 poses a second) its noise cuts flights short, and a short flight
        # cannot tell its drag; the fit says how far toward the net it goes on
        a, b = d.events.freefall
        # not the rows just before the net: the grid interpolates between the last free sample
        # and the first caught one, so up to one sample interval before it is part catch
        stop = d.events.net_passed - int(np.ceil(rec.object_interval_s / rec.dt - 1e-9))
        b = grow_flight(times, po, a, b, max(b, stop), ev, tg, rec.k_bounds,
                        rec.timing_noise)  # fmt: skip
        if b != d.events.freefall[1]:
            d.events.freefall = (a, b)
            d.info.extra["freefall"] = [float(times[a]), float(times[b - 1])]
    try:
        free[j] = fit_free_flight(d, times, po, ev, tg, rec.k_bounds, rec.dt, rec.timing_noise)
    except TargetError as exc:
        reject(d, exc.code, exc.detail, rec)


def _target_demo(
    d: DemoAnalysis, rec: RecordingGrid, k: float, free: FreeFit, k_spread: float
) -> bool:
    """Fit ``d``'s target with the drag ``k``, refining the release on the flight where
    configured and settling a flight the fit found; record the target, its fit and its
    uncertainty. Returns False when ``d`` is rejected instead."""
    times, po, ev, tg = rec.times, rec.po, rec.ev, rec.tg
    d.info.extra["drag_k_free"] = free[1]
    errors = fit_targets(d, times, po, k, free[0], ev, tg)
    if tg.method not in errors and ev.refine_release == "flight" and "drag" in d.fits:
        errors = _refine_on_flight(d, rec, k, errors)
    if tg.method not in errors and d.info.extra.get("freefall_by") == "fit":
        errors = _settle_fit_flight(d, rec, k)
    d.info.extra.pop("freefall_stop", None)
    d.info.extra.pop("freefall_end", None)
    if tg.method in errors:
        err = errors[tg.method]
        reject(d, err.code, err.detail, rec)
        return False
    fit = d.fits[tg.method]
    d.info.target = fit.target.tolist()
    d.info.extra["fit_rms"] = fit.rms
    flight_uncertainty(d, times, po, k, _k_sigma(free[2], k_spread, tg), ev, tg)
    if fit.drag_k is not None:
        d.info.extra["drag_k"] = fit.drag_k
    return True


def _refine_on_flight(
    d: DemoAnalysis, rec: RecordingGrid, k: float, errors: dict[str, TargetError]
) -> dict[str, TargetError]:
    """The release refined on the fitted flight (``events.refine_release = "flight"``): where
    held samples led the segment, the flight starts at the refined release and is refitted.
    Returns the target fits' errors after it (``errors``, updated in place)."""
    tg, e = rec.tg, d.events
    assert e is not None
    try:
        start = _refine_release_once(d, rec, k, errors)
    except TargetError as exc:
        if exc.code == "flight_occluded" and d.info.extra.get("release_method") == "flight":
            # the acceleration test's run ended early (a noise hole): from the refined
            # release on, the fit says how far the flight goes
            d.info.extra["freefall_by"] = "fit"
            d.info.extra["freefall_end"] = e.freefall[1]
            errors.pop(tg.method, None)
        else:
            errors[tg.method] = exc
        return errors
    if start is not None and d.info.extra.get("freefall_by") != "fit":
        # held samples led the segment: refit from the release
        e.freefall = (start, e.freefall[1])
        d.info.extra["freefall"][0] = float(rec.times[start])
        return fit_targets(d, rec.times, rec.po, k, None, rec.ev, tg)
    if any(f.startswith("release_inconsistent") for f in d.info.extra.get("flags", [])):
        _release_without_held_head(d, rec, k)
    return errors


#: An object this close to where the effector holds it (m) is still held.
HELD_TOLERANCE_M = 0.01


def _release_without_held_head(d: DemoAnalysis, rec: RecordingGrid, k: float) -> None:
    """For a release the evidence disputes (``release_inconsistent``): where the flight segment
    begins with samples still where the effector holds the object (within
    ``HELD_TOLERANCE_M``; at a low rate a held sample passes the drag test), the release is
    refined once more on a fit without them, and that release is kept when the flight traced
    back then meets the held object closer. The targets stay those of the whole segment: the
    samples just after the release that the head also drops tell the flight best."""
    e = d.events
    assert e is not None
    off = held_offset(d, rec.grid, rec.config, rec.po)
    if off is None:
        off = rec.held_offset
    if off is None:
        return
    a, b = e.freefall
    pe, qe, po = rec.pe[a:b], rec.grid.orientations["effector"][a:b], rec.po[a:b]
    ok = np.isfinite(pe).all(1) & np.isfinite(qe).all(1) & np.isfinite(po).all(1)
    sep = np.full(b - a, np.inf)
    if ok.any():
        sep[ok] = np.linalg.norm(po[ok] - pe[ok] - Rotation.from_quat(qe[ok]).apply(off), axis=1)
    lead = int(np.argmax(sep >= HELD_TOLERANCE_M)) if (sep >= HELD_TOLERANCE_M).any() else 0
    if not lead or b - a - lead < samples(rec.ev.min_freefall_s, rec.dt):
        return
    extra = d.info.extra
    flags, gap = list(extra.get("flags", [])), extra.get("release_gap_m")
    kept = (e.freefall, e.release_time, e.release_index, d.info.release_time, dict(d.fits),
            flags, gap, list(extra["freefall"]))  # fmt: skip
    e.freefall = (a + lead, b)
    extra["freefall"][0] = float(rec.times[a + lead])
    better = False
    if rec.tg.method not in fit_targets(d, rec.times, rec.po, k, None, rec.ev, rec.tg):
        try:
            refine_release(d, rec.times, rec.grid, rec.config, rec.po, rec.held_offset)
            better = float(extra.get("release_gap_m", np.inf)) < float(kept[6] or np.inf)
        except TargetError:
            better = False
    release = (e.release_time, e.release_index, extra.get("flags", []), extra.get("release_gap_m"))
    e.freefall, e.release_time, e.release_index, d.info.release_time = kept[:4]
    d.fits = kept[4]
    extra["flags"], extra["release_gap_m"], extra["freefall"] = kept[5], kept[6], kept[7]
    for method, fit in d.fits.items():
        extra[f"target_{method}"] = fit.target.tolist()
    if better:
        e.release_time, e.release_index, extra["flags"], extra["release_gap_m"] = release
        d.info.release_time = e.release_time


def _refine_release_once(
    d: DemoAnalysis, rec: RecordingGrid, k: float, errors: dict[str, TargetError]
) -> int | None:
    """``refine_release`` of ``d``; when it fails, once more from just after the Eq. 13 release
    (the conservative start) if enough flight is left there, the targets refitted from it
    (``errors`` replaced in place by the refit's). Raises the TargetError that decides."""
    times, ev, tg, e = rec.times, rec.ev, rec.tg, d.events
    assert e is not None
    try:
        return refine_release(d, times, rec.grid, rec.config, rec.po, rec.held_offset)
    except TargetError:
        # held samples may lead a segment searched from before the Eq. 13 release:
        # once more from just after it (the conservative start), if flight is left
        late = int(np.searchsorted(times, d.info.extra["release_eq13_time"]))
        late += samples(ev.freefall_skip_s, rec.dt)
        if late <= e.freefall[0] or e.freefall[1] - late < samples(ev.min_freefall_s, rec.dt):
            raise
        e.freefall = (late, e.freefall[1])
        d.info.extra["freefall"][0] = float(times[late])
        errors.clear()
        errors.update(fit_targets(d, times, rec.po, k, None, ev, tg))
        if tg.method in errors:
            raise errors[tg.method] from None
        return refine_release(d, times, rec.grid, rec.config, rec.po, rec.held_offset)


def _settle_fit_flight(d: DemoAnalysis, rec: RecordingGrid, k: float) -> dict[str, TargetError]:
    """A flight found by the fit (no acceleration test) starts at the refined release: from
    there it is grown to where the fit stops predicting it, fitted, and the release refined
    again on the new fit, until the start no longer moves (at most three times). Returns the
    target fits' errors (``flight_occluded`` when too little flight is left)."""
    times, po, ev, tg = rec.times, rec.po, rec.ev, rec.tg
    need = samples(ev.min_freefall_s, rec.dt)
    stop = int(d.info.extra["freefall_stop"])
    e = d.events
    assert e is not None
    errors: dict[str, TargetError] = {}
    for _ in range(3):
        start = int(np.searchsorted(times, e.release_time + ev.freefall_skip_s - 1e-9))
        while start < stop and not np.isfinite(po[start]).all():
            start += 1
        end = grow_flight(times, po, start, min(stop, start + need), stop, ev, tg, rec.k_bounds,
                          rec.timing_noise)  # fmt: skip
        if end - start < need:
            return {tg.method: TargetError(
                "flight_occluded", "too little free flight is seen after the release to fit it"
            )}  # fmt: skip
        moved = (start, end) != e.freefall
        e.freefall = (start, end)
        d.info.extra["freefall"] = [float(times[start]), float(times[end - 1])]
        d.info.extra["freefall_end"] = end
        try:
            fit_free_flight(d, times, po, ev, tg, rec.k_bounds, rec.dt, rec.timing_noise)
        except TargetError as exc:
            return {tg.method: exc}
        errors = fit_targets(d, times, po, k, None, ev, tg)
        if tg.method in errors or not moved:
            break
        try:
            refine_release(d, times, rec.grid, rec.config, po, rec.held_offset)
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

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

from mimic.preprocess.analysis import DemoAnalysis
from mimic.preprocess.config import TargetConfig
from mimic.preprocess.flight import (
    centre_of_mass,
    fit_free_flight,
    fit_targets,
    flight_uncertainty,
    grow_flight,
    refine_release,
    session_pivot,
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


def fit_flights(
    rec: RecordingGrid, demos: list[DemoAnalysis], progress: Callable[[float], None] | None = None
) -> Flights:
    """Fit every demonstration's flight and target (rejecting those that fail); ``progress``
    is told the fraction done (0.5..1, the second half of the demos' work)."""
    rec, pivot, warnings = _on_centre_of_mass(rec, demos)
    free = _free_flights(rec, demos)
    pool = _pool_drag(rec, free)
    for j, d in enumerate(demos):
        if j not in free or d.events is None:
            continue
        target = partial(_target_demo, d, rec, pool.k_of[j], free[j], pool.spread)
        contained(d, rec, "target", target)
        if progress:
            progress(0.5 + 0.5 * (j + 1) / max(1, len(demos)))
    return Flights(
        pool.k_rec,
        pool.spread,
        None if pivot is None else pivot.tolist(),
        warnings + pool.warnings,
    )


def _on_centre_of_mass(
    rec: RecordingGrid, demos: list[DemoAnalysis]
) -> tuple[RecordingGrid, np.ndarray | None, list[str]]:
    """With ``target.pivot = "auto"``: a tumbling object's tracked point circles its centre of
    mass, so the offset is found from the tumbling flights and the object's positions become
    its centre of mass's. Returns the grid to fit on, the offset (or None) and a warning."""
    if rec.tg.pivot != "auto":
        return rec, None, []
    qo = rec.grid.orientations["object"]
    pivot, n_pivot = session_pivot(demos, rec.times, rec.po, qo, rec.ev, rec.tg, rec.k_bounds)
    if pivot is None:
        return rec, None, []
    warning = (
        f"{rec.source}: the object's tracked point is {100 * np.linalg.norm(pivot):.1f} cm "
        f"from its centre of mass (o = {np.round(pivot, 3).tolist()} m in its body frame, "
        f"from {n_pivot} tumbling flights): targets are where the centre of mass lands"
    )
    return replace(rec, po=centre_of_mass(rec.po, qo, pivot)), pivot, [warning]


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
    try:
        free[j] = fit_free_flight(d, times, po, ev, tg, rec.k_bounds, rec.dt, rec.timing_noise)
    except TargetError as exc:
        reject(d, exc.code, exc.detail, rec)


def _pool_drag(rec: RecordingGrid, free: dict[int, FreeFit]) -> DragPool:
    """The drag coefficient of each throw: given, or its free fit's shrunk toward the
    recording's estimate (``target.shrink_drag``)."""
    tg = rec.tg
    if tg.drag_k is not None:
        return DragPool(dict.fromkeys(free, float(tg.drag_k)), float(tg.drag_k), 0.0)
    if not free:
        return DragPool({}, None, 0.0)
    idx = sorted(free)
    shrunk, k_s, k_spread = shrink_drag(
        np.array([free[j][1] for j in idx]), np.array([free[j][2] for j in idx]), rec.k_bounds
    )
    pool = DragPool({j: float(k) for j, k in zip(idx, shrunk, strict=True)}, k_s, k_spread)
    if k_s is None:
        pool.warnings.append(
            f"{rec.source}: no flight identifies the drag; each throw keeps its fit"
        )
    return pool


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
    return errors


def _refine_release_once(
    d: DemoAnalysis, rec: RecordingGrid, k: float, errors: dict[str, TargetError]
) -> int | None:
    """``refine_release`` of ``d``; when it fails, once more from just after the Eq. 13 release
    (the conservative start) if enough flight is left there, the targets refitted from it
    (``errors`` replaced in place by the refit's). Raises the TargetError that decides."""
    times, ev, tg, e = rec.times, rec.ev, rec.tg, d.events
    assert e is not None
    try:
        return refine_release(d, times, rec.grid, rec.config, rec.po)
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
        return refine_release(d, times, rec.grid, rec.config, rec.po)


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
            refine_release(d, times, rec.grid, rec.config, po)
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

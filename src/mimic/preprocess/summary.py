"""Figures of the preprocess summary (the trust of the kept throws), why a recording gave no
demonstration (what it holds, which key to set), and the summary as JSON. The summary's text
(one line per file, the demonstrations table) is rendered by ``mimic.cli.present_recordings``."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from mimic.preprocess.analysis import RecordingAnalysis
from mimic.preprocess.config import SessionConfig
from mimic.preprocess.records import TrustFigure


def trust_figures(extras: list[dict[str, Any]]) -> dict[str, TrustFigure]:
    """Median and worst of each kept throw's ``target_sigma_m`` and ``flight_tail_error_m``."""
    out: dict[str, TrustFigure] = {}
    for key in ("target_sigma_m", "flight_tail_error_m"):
        v = [float(e[key]) for e in extras if e.get(key) is not None]
        if v:
            out[key] = {"median": float(np.median(v)), "worst": float(np.max(v))}
    return out


def no_demo_reason(rec: RecordingAnalysis, config: SessionConfig) -> str:
    """Why a recording gave no demonstration: what it holds and which key to set."""
    spots = ", ".join(sp.describe() for sp in rec.spots[:4]) or "none"
    head = f"{rec.source}: dwell spots {spots}"
    if rec.split_mode == "windows":
        if not rec.demos:
            return f"{rec.source}: no tracked stretch of the effector is a window"
        reasons = Counter(d.code for d in rec.demos)
        listed = ", ".join(f"{c} x{n}" for c, n in reasons.most_common())
        first = next((d.info.reason for d in rec.demos if d.info.reason), "")
        return (
            f"{rec.source}: {len(rec.demos)} windows, all rejected ({listed}; the first: {first})"
        )
    if rec.datum_xy is None:
        return (
            f"{head}; no rest spot is followed by a throw: set [split] datum_xy = [x, y] (where "
            "the tool rests before each throw) or check [bodies] effector"
        )
    datum = f"({rec.datum_xy[0]:.2f}, {rec.datum_xy[1]:.2f})"
    if not rec.demos:
        return (
            f"{head}; no rest of {config.split.dwell_s:g} s at the datum {datum} is followed by a "
            "motion: set [split] datum_xy (or dwell_s, tolerance_xy_m)"
        )
    reasons = Counter(d.code for d in rec.demos)
    listed = ", ".join(f"{c} x{n}" for c, n in reasons.most_common())
    hint = {
        "no_release": "[bodies] object (is it the thrown body?) or [events] release_distance_m",
        "flight_occluded": "[events] freefall_accel_tol_mps2 or min_freefall_s",
        "bad_flight_fit": "[target] max_fit_rms_m",
        "net_not_passed": "[bodies] net or [events] throw_axis",
        "no_plane_crossing": "[target] plane_z",
    }.get(reasons.most_common(1)[0][0], "the [events] thresholds")
    n = len(rec.demos)
    return f"{head}; {n} candidate throws at {datum}, all rejected ({listed}): check {hint}"


def jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj

"""``mimic inspect``: what is in a recording, per body or topic, as a dict (for ``--json``) or a
rich table.

For each body/topic: message type, sample count, mean rate ((N - 1) / duration over all samples),
duration, the largest gap between consecutive *tracked* samples (seconds, and where it starts,
relative to the track's first sample), and the number of NaN (occluded / lost) samples; for the
file, which clock its stamps are on (``mimic.recording.clock``: exposure, arrival, irregular or
grid, the fitted camera rate and drift, burst gaps, jitter, dropped frames) and what ``mimic
preprocess`` does about it. Bags also list their other (non-pose) topics; C3D files and
Qualisys 3D exports also summarise their raw markers; Motive and Qualisys exports and paper-layout
CSVs show a few header facts.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import RecordingError
from mimic.recording.model import BodyTrack, Recording


def summarize_track(track: BodyTrack) -> dict[str, Any]:
    """Counts, rate, duration, largest tracking gap and NaN samples of one track."""
    n = len(track)
    # drivers publish all-zero poses / zero quaternions when tracking is lost: not tracked
    qn = np.linalg.norm(np.nan_to_num(track.orientations), axis=1)
    zero = track.valid & ((qn < 1e-6) | np.all(track.positions == 0.0, axis=1))
    valid = track.valid & ~zero
    t = track.times
    start = float(t[0]) if n else None
    duration = track.duration
    rate = (n - 1) / duration if n > 1 and duration > 0 else None
    gap = gap_at = None
    tv = t[valid]
    if len(tv) > 1:
        d = np.diff(tv)
        i = int(np.argmax(d >= d.max() - 1e-9))  # first of near-equal gaps, not float noise
        gap, gap_at = float(d[i]), float(tv[i] - t[0])
    return {
        "name": track.name,
        "topic": track.topic or track.name,
        "msgtype": track.msgtype,
        "samples": n,
        "tracked": int(valid.sum()),
        "nan": int(n - valid.sum()),
        "zero_poses": int(zero.sum()),
        "rate_hz": rate,
        "duration_s": duration,
        "start_s": start,
        "end_s": float(t[-1]) if n else None,
        "largest_gap_s": gap,
        "largest_gap_at_s": gap_at,
    }


def _marker_summary(markers: Any) -> dict[str, Any]:
    """Raw C3D markers: how many, how many have gaps, the most hidden one (total frames) and the
    longest contiguous gap of any marker (frames)."""
    vis = np.isfinite(markers.positions).all(axis=2)  # frames x markers
    hidden = (~vis).sum(axis=0)
    longest = np.zeros(vis.shape[1], dtype=int)
    for j in np.flatnonzero(hidden):
        run = np.concatenate([[0], (~vis[:, j]).astype(np.int8), [0]])
        edges = np.flatnonzero(np.diff(run))
        longest[j] = int((edges[1::2] - edges[0::2]).max())
    most = int(np.argmax(hidden)) if len(hidden) else 0
    worst = int(np.argmax(longest)) if len(longest) else 0
    any_gap = bool(len(hidden)) and hidden[most] > 0
    return {
        "count": len(markers.labels),
        "frames": int(vis.shape[0]),
        "rate_hz": markers.rate,
        "first_frame": markers.first_frame,
        "with_gaps": int((hidden > 0).sum()),
        "most_hidden_marker": markers.labels[most] if any_gap else None,
        "most_hidden_frames": int(hidden[most]) if any_gap else 0,
        "longest_gap_marker": markers.labels[worst] if any_gap else None,
        "longest_gap_frames": int(longest[worst]) if any_gap else 0,
        "labels": list(markers.labels),
    }


def summarize_recording(
    path: str | os.PathLike[str],
    *,
    z_up: bool = False,
    bodies: list[str] | Mapping[str, Sequence[str]] | None = None,
) -> dict[str, Any]:
    """Summary dict of one recording file (RecordingError when it cannot be read); ``bodies``
    as ``read_recording``'s (names, or marker sets by body name for C3D / Qualisys 3D)."""
    from mimic.recording.reader import detect_format, read_recording

    path = Path(path)
    kind = detect_format(path)
    out: dict[str, Any] = {"path": str(path), "format": kind, "bodies": []}
    rec: Recording | None = None
    if kind == "c3d":
        from mimic.recording.c3d import default_marker_sets, read_c3d_markers

        markers = read_c3d_markers(path)
        out["markers"] = _marker_summary(markers)
        if default_marker_sets(markers.labels) or bodies:
            rec = read_recording(path, bodies=bodies)
    else:
        rec = read_recording(path, bodies=bodies, z_up=z_up)
    if kind == "qualisys-tsv":
        from mimic.recording.qualisys_tsv import read_qualisys_tsv_data

        data = read_qualisys_tsv_data(path)
        if data.kind == "3D":
            out["markers"] = _marker_summary(data)
            out["markers"]["unlabelled"] = list(data.unlabelled)
        keep = ("FILE_VERSION", "NO_OF_FRAMES", "FREQUENCY", "NO_OF_MARKERS", "NO_OF_BODIES",
                "DATA_INCLUDED", "TIME_STAMP")  # fmt: skip
        out["header"] = {k: " ".join(data.header[k]) for k in keep if k in data.header}
    elif kind == "paper-csv":
        from mimic.recording.paper_csv import paper_csv_layout

        layout = paper_csv_layout(path)
        out["header"] = {"time column": layout.time, "bodies": ", ".join(layout.bodies)}
        if layout.ignored:
            out["header"]["ignored columns"] = ", ".join(layout.ignored)
    if rec is not None:
        from mimic.recording.clock import analyse_clock

        out["format"] = rec.format
        out["bodies"] = [summarize_track(tr) for tr in rec.bodies.values()]
        if rec.bodies:
            from mimic.recording.stale import drop_fill_repeats

            fills = drop_fill_repeats(rec.bodies)
            for body, (_, rep) in zip(out["bodies"], fills.values(), strict=True):
                body["distinct_samples"] = rep.distinct
                body["distinct_rate_hz"] = rep.distinct_rate_hz
                body["forward_filled"] = rep.filled
            filled = [rep for _, rep in fills.values() if rep.filled]
            if filled:  # the clock of the poses themselves, not of the grid they were put on
                out["forward_fill"] = filled[0].describe()
            report, _ = analyse_clock([_without_lone_stamps(tr) for tr, _ in fills.values()])
            report.action = {
                "arrival": "preprocess recovers the capture clock",
                "exposure": "preprocess snaps the stamps to the lattice",
                "grid": "preprocess keeps the stamps, moved half a step earlier",
            }.get(report.kind.split()[0], "preprocess keeps the stamps")
            out["clock"] = report.to_dict()
            out["clock"]["summary"] = report.describe()
    if kind == "bag":
        out["other_topics"] = _other_topics(path, rec)
    elif kind == "motive-csv":
        from mimic.recording.motive_csv import motive_metadata

        meta = motive_metadata(path)
        keep = ("Format Version", "Take Name", "Capture Frame Rate", "Export Frame Rate",
                "Rotation Type", "Length Units", "Coordinate Space")  # fmt: skip
        out["header"] = {k: meta[k] for k in keep if k in meta}
    if not out["bodies"] and not out.get("markers"):
        raise RecordingError(path, "empty recording: no bodies, topics or markers")
    return out


def _other_topics(path: Path, rec: Recording | None) -> list[dict[str, Any]]:
    """Topics of a bag that are not read as poses (with their type and message count)."""
    try:
        from mimic.recording.rosbag import bag_topics
    except ImportError:  # the bag reader is not installed yet
        return []
    pose = {tr.topic or tr.name for tr in rec.bodies.values()} if rec else set()
    return [
        {"topic": topic, "msgtype": msgtype, "count": int(count)}
        for topic, msgtype, count in bag_topics(path)
        if topic not in pose
    ]


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def print_summary(summary: dict[str, Any], console: Any) -> None:
    """Print one file's summary as a rich table (plus other topics / markers below it).

    Every string from the file (names, topics, types, header values) is printed with control
    characters escaped (``\\x1b``, never a raw escape sequence to the terminal) and rich markup
    escaped (a body named ``[bold]x`` prints as that)."""
    from mimic.terminal import print_table

    summary = terminal_safe(summary)
    # names are never split inside a word and numbers never cut: at a narrow width the columns
    # go to a second table that repeats the name (mimic.terminal)
    rows = []
    for b in summary["bodies"]:
        gap = b["largest_gap_s"]
        nan = f"{b['nan']}" + (f" ({100 * b['nan'] / b['samples']:.1f}%)" if b["nan"] else "")
        rows.append(
            (
                b["topic"],
                b["msgtype"].replace("/msg/", "/"),  # nav_msgs/Odometry: shorter for the table
                str(b["samples"]),
                _fmt(b["rate_hz"], ".2f"),
                _fmt(b["duration_s"], ".3f"),
                _fmt(gap, ".4f"),
                _fmt(b["largest_gap_at_s"], ".3f"),
                nan,
            )
        )
    console.print(f"{summary['path']}  \\[{summary['format']}]", highlight=False)
    headers = ["body / topic", "type", "N", "Hz", "dur s", "max gap s", "gap at +s", "NaN"]
    print_table(console, headers, rows, key=1, left=(0, 1), markup=True)
    if summary.get("forward_fill"):
        console.print(
            f"  forward-filled: {summary['forward_fill']}; preprocess drops the repeats",
            highlight=False,
        )
    if summary.get("clock"):
        console.print(f"  {summary['clock']['summary']}", highlight=False)
    if summary.get("header"):
        console.print(
            "  header: " + ", ".join(f"{k}={v}" for k, v in summary["header"].items()),
            highlight=False,
        )
    for t in summary.get("other_topics", []):
        console.print(
            f"  other topic {t['topic']} ({t['msgtype']}): {t['count']} messages", highlight=False
        )
    m = summary.get("markers")
    if m:
        line = (
            f"  markers: {m['count']} at {m['rate_hz']:g} Hz, {m['frames']} frames from frame "
            f"{m['first_frame']}; {m['with_gaps']} with gaps"
        )
        if m["most_hidden_marker"]:
            line += (
                f"; most hidden {m['most_hidden_marker']} ({m['most_hidden_frames']} frames), "
                f"longest gap {m['longest_gap_frames']} frames ({m['longest_gap_marker']})"
            )
        console.print(line, highlight=False)
        if not summary["bodies"]:
            console.print(
                "  no marker set with a 'Subject:' prefix and >= 3 markers: no rigid bodies "
                "(name one with --bodies NAME=MARKER,MARKER,MARKER)",
                highlight=False,
            )


def terminal_safe(obj: Any) -> Any:
    """``obj`` with every string made safe for a rich console: non-printable characters as
    Python escapes (``\\x1b``, ``\\u200b``), rich markup escaped."""
    from rich.markup import escape

    if isinstance(obj, str):
        return escape("".join(c if c.isprintable() else ascii(c)[1:-1] for c in obj))
    if isinstance(obj, dict):
        return {k: terminal_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [terminal_safe(v) for v in obj]
    return obj


def summaries_json(summaries: list[dict[str, Any]]) -> str:
    """``mimic inspect --json``: the summaries (or ``{"path", "error"}`` entries) as one
    standard JSON document (non-finite numbers as null)."""
    import json

    from mimic.io_utils import _finite

    return json.dumps(_finite(summaries), indent=2)


#: A stamp this far (seconds) from both neighbours is no sample of the take (an unset header,
#: a clock glitch): pre-processing drops it too (``mimic.preprocess.resample.SEGMENT_GAP_S``).
LONE_STAMP_GAP_S = 5.0


def _without_lone_stamps(track: BodyTrack) -> BodyTrack:
    """``track`` without samples stamped more than LONE_STAMP_GAP_S from both neighbours, for
    the clock model: its frame lattice would otherwise span the jump (one stamp shifted by
    1e7 s asked for 8.9 GiB)."""
    t = np.asarray(track.times, dtype=np.float64)
    if len(t) < 3:
        return track
    order = np.argsort(t, kind="stable")
    ts = t[order]
    gap_before = np.r_[np.inf, np.diff(ts)]
    gap_after = np.r_[np.diff(ts), np.inf]
    lone = (gap_before > LONE_STAMP_GAP_S) & (gap_after > LONE_STAMP_GAP_S)
    if not lone.any():
        return track
    keep = np.ones(len(t), dtype=bool)
    keep[order[lone]] = False
    import dataclasses

    return dataclasses.replace(
        track,
        times=t[keep],
        positions=np.asarray(track.positions)[keep],
        orientations=np.asarray(track.orientations)[keep],
    )

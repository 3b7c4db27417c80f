"""What ``mimic simulate`` and ``mimic preprocess`` print, rendered from what the libraries
return: the simulated session's one-line summary (from its truth file), and the preprocess
summary's warnings, demonstrations table and one line per file (datum, clock, drag)."""

from __future__ import annotations

import os
import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mimic.mocap_sim.config import SimConfig
    from mimic.mocap_sim.truth import TruthFile
    from mimic.preprocess.records import FileRow, PreprocessSummary, SessionRow


def describe_truth(truth: TruthFile, out: str | os.PathLike[str], config: SimConfig) -> str:
    """The one-line summary ``mimic simulate`` prints of what it wrote."""
    from mimic.mocap_sim.files import truth_path

    rows = truth["demos"]
    n_ab = sum(d["kind"] == "aborted" for d in rows)
    n_oc = sum(d["kind"] == "flight_occluded" for d in rows)
    rec = truth["recording"]
    fam = f"family {config.family}, " if config.family else ""
    extra = ""
    delivery = truth.get("delivery")
    fill = None if delivery is None else delivery["forward_fill_hz"]
    window = None if delivery is None else delivery["window_s"]
    stamps = "grid" if fill else truth["stamp_clock"]
    if fill:
        bursts = " of bursts" if delivery and delivery["burst_interval_s"] else ""
        extra += f", forward-filled {fill:g} Hz grid{bursts}"
    if window:
        extra += f", {len(rows)} windows of {window:g} s"
    if truth.get("tumble"):
        extra += ", tumbling bottle"
    return (
        f"wrote {rec['format']} recording {out} and truth {truth_path(out)}: {len(rows)} demos "
        f"({n_ab} aborted, {n_oc} flight occluded), {fam}style {truth['style']}, seed "
        f"{truth['seed']}, {truth['duration_s']:.1f} s at {truth['camera_rate_hz']:g} Hz, "
        f"{truth['net']['kind']} net, {stamps} stamps, throws along "
        f"{truth['throw_axis']}{extra}"
    )


def describe_session(session: SessionRow) -> str:
    """One line on what the files of one ``preprocess`` share: the drag, the held offset and
    a tumbling object's pivot, pooled over all of them."""
    parts = [f"the {session['recordings']} recordings are one session"]
    if session["drag_k"] is not None:
        parts.append(
            f"drag k {session['drag_k']:.3f} 1/m pooled over all their throws, between throws "
            f"+-{session['drag_spread']:.3f}"
        )
    if session["held_offset_m"] is not None:
        held = ", ".join(f"{x:+.3f}" for x in session["held_offset_m"])
        parts.append(f"object held at ({held}) m in the effector frame (median)")
    if session["pivot_offset_m"] is not None:
        pivot = ", ".join(f"{x:+.3f}" for x in session["pivot_offset_m"])
        parts.append(f"pivot ({pivot}) m from the object's centre of mass")
    return "; ".join(parts)


def describe_file_summary(f: FileRow, drag: bool = True) -> str:
    """One line on what pre-processing found in a file: datum, clock, drag (``drag`` False:
    the session's line gives it)."""
    parts = []
    if f.get("split") == "windows":
        parts.append("split by windows (already cut: each tracked stretch is one demonstration)")
    datum, c = f.get("datum_xy"), f.get("clock")
    if datum is not None:
        parts.append(f"datum ({datum[0]:.2f}, {datum[1]:.2f}) m")
    if c:
        rate = f", {c['rate_hz']:.3f} Hz" if c.get("rate_hz") else ""
        parts.append(f"{c['kind']} stamps{rate} ({c['action']})")
    if drag and f.get("drag_k") is not None:
        parts.append(f"drag k {f['drag_k']:.3f} 1/m, between throws +-{f['drag_spread']:.3f}")
    return "; ".join(parts)


#: A warning said of more files than this is printed once, with the count (summary.json
#: keeps every one).
FOLD_FILES = 3


def summary_warnings(summary: PreprocessSummary) -> list[str]:
    """The warnings of a ``preprocess`` summary, then one per file that could not be used. A
    warning that many files share (the same words, their figures aside: a session of one CSV
    per window says the same of every window) is printed once, where it first came, with the
    number of files."""
    skipped = [f"file skipped: {f['reason']}" for f in summary["files"] if f["status"] != "ok"]
    return [*_folded(summary["warnings"], [f["path"] for f in summary["files"]]), *skipped]


def _folded(lines: list[str], paths: list[str]) -> list[str]:
    """``lines`` with each kind that more than ``FOLD_FILES`` lines share (the same words but
    for the file and the figures) printed once, where it first came, with the count."""
    paths = sorted(paths, key=len, reverse=True)
    kinds = [_warning_kind(line, paths) for line in lines]
    count: dict[str, int] = {}
    for kind in kinds:
        count[kind] = count.get(kind, 0) + 1
    out, said = [], set()
    for line, kind in zip(lines, kinds, strict=True):
        if count[kind] <= FOLD_FILES:
            out.append(line)
        elif kind not in said:
            said.add(kind)
            out.append(
                f"{line} (and {count[kind] - 1} more files like it: summary.json lists them)"
            )
    return out


def _warning_kind(warning: str, paths: list[str]) -> str:
    """``warning`` without the file it names and its figures: what many files may share."""
    for p in paths:
        if warning.startswith(f"{p}: "):
            warning = warning[len(p) + 2 :]
            break
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", warning)


def summary_rows(summary: PreprocessSummary) -> list[tuple[str, str]]:
    """(what, count) rows of the demonstrations table ``mimic preprocess`` prints."""
    s = summary
    rows = [
        ("found", str(s["found"])),
        ("kept", f"{s['kept']} (train {s['train']}, val {s['val']})"),
    ]
    rows += [(f"rejected: {reason}", str(n)) for reason, n in s["rejected"].items()]
    if s.get("flagged"):
        rows.append(("kept but flagged (see warnings)", str(s["flagged"])))
    for key, what in (
        ("target_sigma_m", "target standard error, cm (median / worst)"),
        ("flight_tail_error_m", "flight tail error, cm (median / worst)"),
    ):
        q = s.get("trust", {}).get(key)
        if q:
            rows.append((what, f"{100 * q['median']:.1f} / {100 * q['worst']:.1f}"))
    bad = sum(f["status"] != "ok" for f in s["files"])
    rows.append(("files read", f"{len(s['files']) - bad} of {len(s['files'])}"))
    return rows


def summary_lines(summary: PreprocessSummary, dataset_id: str | None, out: object) -> list[str]:
    """One line per file read (what was found in it), then where the dataset went (if any)."""
    files = summary["files"]
    session = summary.get("session")
    pooled = session is not None and session["recordings"] > 1
    lines = _folded(
        [
            f"{f['path']}: {describe_file_summary(f, drag=not pooled)}"
            for f in files
            if f["status"] == "ok"
        ],
        [f["path"] for f in files],
    )
    if session is not None and pooled:
        lines.append(describe_session(session))
    if dataset_id is not None:
        bad = sum(f["status"] != "ok" for f in files)
        skipped = f" ({bad} of {len(files)} files skipped)" if bad else ""
        lines.append(f"dataset {dataset_id} written to {out}{skipped}")
    return lines

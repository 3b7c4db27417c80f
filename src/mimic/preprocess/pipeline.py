"""The whole pre-processing stage (paper Section 5.2): recordings in, a validated dataset out.

Per recording: the bodies' roles (``bodies``), the capture clock (``mimic.recording.clock``),
clean and resample every body (Eq. 8), split at the datum (Eq. 9), find each demonstration's
events (Eq. 10-15), fit its flight and target (Fig. 4, ``flight``), assemble its features
(Eq. 16). A demonstration that fails a step is kept in the list as ``rejected`` with a reason;
a file that cannot be read is reported and the other files are processed. What is found is
held in the dataclasses of ``analysis``; ``summary`` words it for the user.

The steps live in ``stages`` (clock, split, assembly), ``demo_events`` and ``demo_targets``;
``analyse_recording`` and ``preprocess`` only run them in order and time them.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from mimic.dataset import FORMAT, Dataset, is_dataset_dir, write_dataset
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
from mimic.preprocess.assemble import split_train_val
from mimic.preprocess.bodies import infer_roles, read_bodies
from mimic.preprocess.config import SessionConfig
from mimic.preprocess.demo_events import find_demos
from mimic.preprocess.demo_targets import (
    free_flights,
    pool_drag,
    share_session,
    target_flights,
)
from mimic.preprocess.records import FileRow, PreprocessSummary, SessionRow
from mimic.preprocess.resample import resample_bodies
from mimic.preprocess.stages import (
    Clocked,
    RecordingGrid,
    Segmentation,
    assemble_demos,
    exception_line,
    on_capture_clock,
    split_recording,
    typical_interval,
)
from mimic.preprocess.summary import (
    jsonable,
    no_demo_reason,
    trust_figures,
)
from mimic.recording.model import BodyTrack

__all__ = [
    "DemoAnalysis",
    "PreprocessResult",
    "RecordingAnalysis",
    "analyse_recording",
    "infer_roles",
    "preprocess",
    "read_bodies",
]

STEPS = ("read", "resample", "split", "events", "target", "assemble", "figures", "write")

#: Called with a description and the fraction of the work done (0..1).
ProgressFn = Callable[[str, float], None]


class _Laps:
    """Adds the seconds since the previous lap to a step's entry of ``timings``."""

    def __init__(self, timings: dict[str, float]) -> None:
        self.timings = timings
        self.clock = time.perf_counter()

    def __call__(self, step: str) -> None:
        now = time.perf_counter()
        self.timings[step] = self.timings.get(step, 0.0) + now - self.clock
        self.clock = now


@dataclass
class _Found:
    """One recording up to its demonstrations' events: its clock, grid, split and demos."""

    source: str
    clocked: Clocked
    rec: RecordingGrid
    split: Segmentation
    demos: list[DemoAnalysis]


def analyse_recording(
    tracks: dict[str, BodyTrack],
    config: SessionConfig,
    source: str,
    timings: dict[str, float] | None = None,
    progress: Callable[[float], None] | None = None,
) -> RecordingAnalysis:
    """Find, check and assemble every demonstration of one recording (role -> track): the
    capture clock, the grid (Eq. 8), the split (Eq. 9), each demonstration's events (Eq.
    10-15), flight and target (Fig. 4) and features (Eq. 16); ``timings`` gets each step's
    seconds, ``progress`` the fraction done. The recording is its own session (``preprocess``
    pools the flights of all its files)."""
    lap = _Laps(timings if timings is not None else dict.fromkeys(STEPS, 0.0))
    found = _find_events(tracks, config, source, lap, progress)
    return _analyse_session([found], lap, progress)[0][0]


def _find_events(
    tracks: dict[str, BodyTrack],
    config: SessionConfig,
    source: str,
    lap: _Laps,
    progress: Callable[[float], None] | None = None,
) -> _Found:
    """One recording's capture clock, grid (Eq. 8), split (Eq. 9) and its demonstrations'
    events (Eq. 10-15)."""
    clocked = on_capture_clock(tracks, config, source)
    rs = config.resample
    grid = resample_bodies(clocked.tracks, rs.rate_hz, rs.method, rs.max_gap_s)
    lap("resample")
    rec, split = split_recording(grid, config, source, clocked.timing_noise)
    rec = replace(rec, object_interval_s=typical_interval(clocked.tracks["object"]))
    lap("split")
    demos = find_demos(rec, split, progress)
    lap("events")
    return _Found(source, clocked, rec, split, demos)


def _analyse_session(
    found: list[_Found], lap: _Laps, progress: Callable[[float], None] | None = None
) -> tuple[list[RecordingAnalysis], SessionRow]:
    """The flights, targets (Fig. 4) and features (Eq. 16) of the recordings of one session:
    what they share (the drag, a tumbling object's pivot, the held offset) pooled over all of
    them, then each recording's own. Returns the analyses and what they share."""
    share = share_session([f.rec for f in found], [f.demos for f in found])
    stages = [free_flights(f.rec, f.demos, share) for f in found]
    pools = pool_drag(stages)
    out = []
    for f, stage, pool in zip(found, stages, pools, strict=True):
        flights = target_flights(stage, pool, share, progress)
        lap("target")
        flags = assemble_demos(f.rec, f.demos)
        lap("assemble")
        out.append(
            RecordingAnalysis(
                f.source,
                f.rec.grid,
                f.rec.v,
                f.rec.net_all,
                f.demos,
                f.clocked.warnings + flights.warnings + flags,
                flights.drag_k,
                datum_xy=f.split.datum,
                throw_axis=f.split.axis,
                clock=f.clocked.clock,
                spots=f.split.spots,
                drag_spread=flights.drag_spread,
                split_mode=f.split.mode,
                pivot_offset=flights.pivot_offset,
            )
        )
    first = pools[0] if pools else None
    row: SessionRow = {
        "recordings": len(found),
        "drag_k": first.k_rec if first else None,
        "drag_spread": first.spread if first else 0.0,
        "pivot_offset_m": None if share.pivot is None else share.pivot.tolist(),
        "held_offset_m": None if share.held_offset is None else share.held_offset.tolist(),
    }
    return out, row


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
    _check_request(paths, out_path, val_fraction, overwrite)
    fig_dir: Path | None = None
    if out_path is not None and figures:  # named so that the next run cleans a killed one's
        fig_dir = temp_dir_beside(out_path, "figures~")
    try:
        read = _read_recordings(paths, config, fig_dir, progress)
        kept = _split_kept(read, config, val_fraction, seed)
        summary = _summary(read, kept)
        infos = [d.info for rec in read.analyses for d in rec.demos]
        dataset = None
        if out_path is not None:
            dataset = _write(out_path, read, kept, summary, config, fig_dir, overwrite)
        return PreprocessResult(dataset, infos, summary, read.analyses)
    except OSError as exc:  # a full disk in a figure or the summary: one line naming the dataset
        reason = disk_error(exc)
        if out_path is None or reason is None:
            raise
        raise DiskFullError(out_path, reason) from None
    finally:
        if fig_dir is not None and fig_dir.exists():
            shutil.rmtree(fig_dir, ignore_errors=True)


@dataclass
class _Read:
    """What reading and analysing the recordings gave: a summary row per file (``files``,
    summary.json's), the analyses of those read, the warnings, each step's seconds and what
    the files share (``session``)."""

    files: list[FileRow] = field(default_factory=list)
    analyses: list[RecordingAnalysis] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STEPS, 0.0))
    session: SessionRow | None = None


def _check_request(
    paths: Sequence[str | os.PathLike[str]],
    out_path: Path | None,
    val_fraction: float,
    overwrite: bool,
) -> None:
    """Refuse before any work: an output that is not a dataset (or is an input, or exists
    without ``overwrite``), a validation share outside [0, 1), recordings sharing a stem."""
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


def _read_recordings(
    paths: Sequence[str | os.PathLike[str]],
    config: SessionConfig,
    fig_dir: Path | None,
    progress: ProgressFn | None,
) -> _Read:
    """Read and analyse every recording (a file that cannot be read is reported in its row and
    skipped), drawing each demonstration's figure into ``fig_dir`` if given. RecordingError
    when no file could be read."""
    read = _Read()
    n = len(paths)
    lap = _Laps(read.timings)
    found: list[_Found] = []
    for i, path in enumerate(paths):
        src = str(path)

        def report(frac: float, i: int = i, src: str = src) -> None:
            if progress:
                progress(f"{Path(src).name}", (i + 0.1 + 0.8 * frac) / n)

        if progress:
            progress(f"reading {Path(src).name}", i / n)
        lap.clock = time.perf_counter()
        try:
            tracks = read_bodies(src, config, read.warnings)
            lap("read")
            found.append(_find_events(tracks, config, src, lap, report))
        except Exception as exc:  # this file is lost, never the others
            read.files.append(_error_row(src, exc))
    if progress and found:
        progress("fitting the flights of the session", 0.9)
    lap.clock = time.perf_counter()
    analyses, read.session = _analyse_session(found, lap)
    for rec in analyses:
        read.analyses.append(rec)
        read.warnings += rec.warnings
        read.files.append(_file_row(rec.source, rec))
        if fig_dir is not None:
            _demo_figures(rec, config, fig_dir, read)
    order = {str(p): i for i, p in enumerate(paths)}
    read.files.sort(key=lambda f: order.get(f["path"], 0))
    if not read.analyses:
        why = "; ".join(f["reason"] for f in read.files)
        raise RecordingError(
            ", ".join(str(p) for p in paths), f"no recording could be read ({why})"
        )
    return read


def _error_row(src: str, exc: Exception) -> FileRow:
    """summary.json's row of a file that could not be used: a MimicError's reason, or an
    unexpected exception's one line (a bug met by this file)."""
    if isinstance(exc, MimicError):
        reason = str(exc)
    else:
        reason = (
            f"{src}: internal error: {type(exc).__name__}: {exception_line(exc)} (please report it)"
        )
    return {"path": src, "status": "error", "reason": reason, "found": 0, "kept": 0}


def _file_row(src: str, rec: RecordingAnalysis) -> FileRow:
    """summary.json's row of a recording that was read."""
    return {
        "path": src,
        "status": "ok",
        "reason": "",
        "found": len(rec.demos),
        "kept": sum(d.info.ok for d in rec.demos),
        "drag_k": rec.drag_k,
        "drag_spread": rec.drag_spread,
        "datum_xy": rec.datum_xy,
        "split": rec.split_mode,
        "pivot_offset_m": rec.pivot_offset,
        "clock": rec.clock.to_dict() if rec.clock else None,
        "dwell_spots": [sp.describe() for sp in rec.spots[:5]],
    }


def _demo_figures(
    rec: RecordingAnalysis, config: SessionConfig, fig_dir: Path, read: _Read
) -> None:
    """Each demonstration's figure (Fig. 3-4); one that fails is a warning, never an error."""
    clock = time.perf_counter()
    from mimic.preprocess.figures import demo_figure

    for d in rec.demos:
        try:
            demo_figure(rec, d, config, fig_dir / f"{d.info.id.replace(':', '_')}.png")
        except Exception as exc:  # a figure must never cost the dataset
            read.warnings.append(f"{d.info.id}: figure not drawn ({exc})")
    read.timings["figures"] += time.perf_counter() - clock


def _split_kept(
    read: _Read, config: SessionConfig, val_fraction: float, seed: int
) -> list[DemoAnalysis]:
    """The kept demonstrations, each given its train or val split; MimicError (with each
    recording's reason) when none is kept."""
    kept = [d for rec in read.analyses for d in rec.demos if d.info.ok]
    if not kept:
        raise MimicError(
            "no demonstration kept: " + "; ".join(no_demo_reason(r, config) for r in read.analyses)
        )
    splits = split_train_val([d.info.id for d in kept], val_fraction, seed)
    for d in kept:
        d.info.split = splits[d.info.id]
    return kept


def _summary(read: _Read, kept: list[DemoAnalysis]) -> PreprocessSummary:
    """summary.json: counts, rejection reasons, trust figures, files, warnings and timings (the
    same ``timings`` dict, so the figures and write steps still to come are in it)."""
    demos = [d for rec in read.analyses for d in rec.demos]
    reasons = Counter(d.code for d in demos if not d.info.ok)
    summary: PreprocessSummary = {
        "found": len(demos),
        "kept": len(kept),
        "rejected": dict(sorted(reasons.items())),
        "train": sum(d.info.split == "train" for d in kept),
        "val": sum(d.info.split == "val" for d in kept),
        "flagged": sum(bool(d.info.extra.get("flags")) for d in kept),
        "trust": trust_figures([d.info.extra for d in kept]),
        "files": read.files,
        "warnings": read.warnings,
        "timings_s": read.timings,
    }
    if read.session is not None:
        summary["session"] = read.session
    return summary


def _write(
    out_path: Path,
    read: _Read,
    kept: list[DemoAnalysis],
    summary: PreprocessSummary,
    config: SessionConfig,
    fig_dir: Path | None,
    overwrite: bool,
) -> Dataset:
    """The dataset folder at ``out_path`` with summary.json and the figures (the targets
    figure drawn now), renamed into place in one step."""
    timings = read.timings
    if fig_dir is not None:
        clock = time.perf_counter()
        from mimic.preprocess.figures import targets_figure

        targets_figure(read.analyses, config, fig_dir / "targets.png")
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
            [d.info for rec in read.analyses for d in rec.demos],
            {d.info.id: d.features for d in kept if d.features is not None},
            config.model_dump(mode="json"),
            overwrite=overwrite,
            extra_files=extra,
            rate_hz=config.resample.rate_hz,
        )
    finally:
        summary_file.unlink(missing_ok=True)
    timings["write"] += time.perf_counter() - clock
    return dataset

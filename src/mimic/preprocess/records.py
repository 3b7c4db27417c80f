"""summary.json as typed records (checked by mypy where the summary is built, written and
presented): below ``analysis`` (whose ``PreprocessResult`` carries it) and ``summary`` (which
computes its figures), so neither imports the other for it."""

from __future__ import annotations

from typing import Any, TypedDict


class TrustFigure(TypedDict):
    """Median and worst of one trust figure over the kept throws (m)."""

    median: float
    worst: float


class _FileRowKeys(TypedDict):
    """The keys of every file's row, read or not."""

    path: str
    status: str  # "ok", or "error" (the file could not be read: ``reason`` says why)
    reason: str
    found: int
    kept: int


class FileRow(_FileRowKeys, total=False):
    """summary.json's row of one recording; a file that was read also has what was found in it
    (drag, datum, split mode, pivot offset, the clock report as a dict, the first dwell spots)."""

    drag_k: float | None
    drag_spread: float
    datum_xy: tuple[float, float] | None
    split: str
    pivot_offset_m: list[float] | None
    clock: dict[str, Any] | None
    dwell_spots: list[str]


class SessionRow(TypedDict):
    """What the recordings of one ``preprocess`` call share, pooled over all of them: their
    count, the drag (the session's k, 1/m, and its spread between throws; None where no flight
    identifies it), a tumbling object's pivot offset (m, body frame) and the held object's
    offset in the effector frame (m, the median over the demonstrations)."""

    recordings: int
    drag_k: float | None
    drag_spread: float
    pivot_offset_m: list[float] | None
    held_offset_m: list[float] | None


class _SummaryKeys(TypedDict):
    """The keys of every summary (:class:`PreprocessSummary`)."""

    found: int
    kept: int
    rejected: dict[str, int]
    train: int
    val: int
    flagged: int
    trust: dict[str, TrustFigure]
    files: list[FileRow]
    warnings: list[str]
    timings_s: dict[str, float]


class PreprocessSummary(_SummaryKeys, total=False):
    """summary.json of a dataset (and ``PreprocessResult.summary``): the demonstrations found,
    kept (train / val) and flagged, the rejections by reason, the trust figures
    (``target_sigma_m``, ``flight_tail_error_m``), one row per file, the warnings and each
    step's seconds, and what the files share (``session``; summaries before it lack it)."""

    session: SessionRow

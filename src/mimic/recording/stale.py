"""Stale samples: a pose repeated bit for bit is a forward fill, not an observation.

Scripts that put a recording on a uniform grid by forward fill (the paper's authors' own did,
at 100 Hz, from a driver that delivered camera frames in bursts) repeat the last pose until a new
one arrives: a body's pose then changes only every ~40 ms, and the repeats carry no information
about where it was at their stamps. Velocities differentiated across them are staircases.
Real mocap noise makes two consecutive observations of even a still body differ in the last
bits, so an exact repeat of position *and* orientation marks a fill. :func:`drop_repeats` keeps
the first sample of every run of repeats (the grid time at which that pose first appeared) and
reports what it found; pre-processing calls it before anything else, ``mimic inspect`` says it.
A fill repeats every body at once, so a body whose repeats lie mostly where the other bodies
delivered a new pose, or that never moves at all, is still, not filled, and keeps all its
samples (:func:`drop_fill_repeats`): a still net exported with rounding is static, not missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.recording.clock import LONG_GAP_S
from mimic.recording.model import BodyTrack

#: A body whose exact repeats are at least this share of its samples is on a forward-filled grid.
FILLED_SHARE = 0.2


@dataclass(frozen=True)
class RepeatReport:
    """What :func:`drop_repeats` found in one body's samples."""

    samples: int  # samples in the track
    distinct: int  # samples kept (the first of each run of exact repeats)
    grid_step_s: float  # median spacing of the samples as recorded (the grid's step if filled)
    span_s: float  # time covered by the samples: gaps over LONG_GAP_S (cuts) left out (s)

    @property
    def repeated_share(self) -> float:
        return 1.0 - self.distinct / self.samples if self.samples else 0.0

    @property
    def filled(self) -> bool:
        """Whether the track looks forward-filled onto a grid."""
        return self.repeated_share >= FILLED_SHARE

    @property
    def distinct_rate_hz(self) -> float:
        return (self.distinct - 1) / self.span_s if self.span_s > 0 and self.distinct > 1 else 0.0

    def describe(self) -> str:
        """E.g. "100 Hz grid, 26 Hz distinct samples (74 % exact repeats dropped)"."""
        grid = 1.0 / self.grid_step_s if self.grid_step_s > 0 else float("nan")
        return (
            f"{grid:.0f} Hz grid, {self.distinct_rate_hz:.0f} Hz distinct samples "
            f"({100 * self.repeated_share:.0f} % exact repeats of the previous pose: forward fill)"
        )


def repeat_mask(track: BodyTrack) -> np.ndarray:
    """True for each sample (in stamp order) whose position and orientation equal the previous
    sample's bit for bit. Untracked (NaN) samples are never repeats: they are losses."""
    p, q = np.asarray(track.positions), np.asarray(track.orientations)
    if len(p) < 2:
        return np.zeros(len(p), dtype=bool)
    same = np.all(p[1:] == p[:-1], axis=1) & np.all(q[1:] == q[:-1], axis=1)
    return np.r_[False, same]


def drop_repeats(
    track: BodyTrack, fresh: np.ndarray | None = None
) -> tuple[BodyTrack, RepeatReport]:
    """``track`` (sorted by stamp) without the forward fill's repeats, and the report.

    A fill repeats the whole row at once, every body at the same grid ticks. A body whose
    repeats do not follow that pattern is no fill and keeps every sample: one whose pose never
    changes at all (a still net exported with rounding: nothing tells its fill from its
    observations, and its pose is known at every stamp), or one whose repeats lie mostly at
    ``fresh`` stamps, where the recording's other bodies delivered a new pose
    (:func:`fresh_stamps`; a fill's repeats lie where the others repeat too, so even a body
    frozen while it was lost stays a fill's). Tracks with fewer than ``FILLED_SHARE`` repeats
    are returned unchanged (a repeat or two is a coincidence or a duplicated message, which the
    cleaning step handles)."""
    order = np.argsort(track.times, kind="stable")
    t = np.asarray(track.times, dtype=np.float64)[order]
    tr = track
    if not np.all(order == np.arange(len(order))):
        tr = _subset(track, order)
    rep = repeat_mask(tr)
    gaps = np.diff(t[np.isfinite(t)])
    step = float(np.median(gaps[gaps > 0])) if np.any(gaps > 0) else 0.0
    span = float(gaps[gaps <= LONG_GAP_S].sum())
    keep = ~rep
    report = RepeatReport(len(t), int(keep.sum()), step, span)
    unfilled = RepeatReport(len(t), len(t), step, span)
    if not report.filled or _never_changes(tr):  # as given: the cleaning step reports order
        return track, unfilled
    if fresh is not None and len(fresh) and np.mean(np.isin(t[rep], fresh)) > 0.5:
        return track, unfilled  # it repeats where the others moved: a still body, no fill
    return _subset(tr, np.flatnonzero(keep)), report


def fresh_stamps(track: BodyTrack) -> np.ndarray:
    """The stamps at which ``track`` delivered a new pose (tracked, and not an exact repeat of
    the one before): where a forward fill's grid had a new frame, if the track moves (a lost
    body's NaN rows say nothing of the grid)."""
    order = np.argsort(track.times, kind="stable")
    tr = track if np.all(order == np.arange(len(order))) else _subset(track, order)
    seen = np.isfinite(tr.positions).all(axis=1) & np.isfinite(tr.orientations).all(axis=1)
    return np.asarray(tr.times, dtype=np.float64)[seen & ~repeat_mask(tr)]


def drop_fill_repeats(tracks: dict[str, BodyTrack]) -> dict[str, tuple[BodyTrack, RepeatReport]]:
    """:func:`drop_repeats` of every body, each told the stamps where the others delivered a
    new pose (a body repeating mostly there follows no fill: the fill repeats every body at
    once)."""
    fresh = {name: fresh_stamps(tr) for name, tr in tracks.items()}
    out = {}
    for name, tr in tracks.items():
        others = [f for other, f in fresh.items() if other != name]
        out[name] = drop_repeats(tr, np.unique(np.concatenate(others)) if others else None)
    return out


def _never_changes(tr: BodyTrack) -> bool:
    """Whether every tracked sample of ``tr`` has one and the same pose, bit for bit."""
    p, q = np.asarray(tr.positions), np.asarray(tr.orientations)
    ok = np.isfinite(p).all(axis=1) & np.isfinite(q).all(axis=1)
    return bool(ok.sum() > 1 and (p[ok] == p[ok][0]).all() and (q[ok] == q[ok][0]).all())


def _subset(tr: BodyTrack, idx: np.ndarray) -> BodyTrack:
    return BodyTrack(
        name=tr.name,
        times=np.asarray(tr.times)[idx],
        positions=np.asarray(tr.positions)[idx],
        orientations=np.asarray(tr.orientations)[idx],
        source=tr.source,
        format=tr.format,
        topic=tr.topic,
        msgtype=tr.msgtype,
    )

"""Which frames a burst's held samples were captured in, when a frame was dropped near them.

A driver that stamps on arrival delivers a stall's queue as one burst: only its last sample is
stamped on time, and the held ones before it are counted back one frame each
(:func:`mimic.recording.clock._frame_indices`). That count assumes every frame lost between the
previous sample and the burst was lost *before* the burst. When a frame was dropped *inside*
the burst, the held samples before the hole were captured a frame earlier than counted, and at
throwing speed (3-10 m/s) a sample placed one frame late sits 2-15 cm off its path: the
object seems to leave the hand and come back. The stamps cannot tell the two apart; the
positions can, since a body moves smoothly from frame to frame. Each such burst is placed where
a cubic through its neighbours fits best.
"""

from __future__ import annotations

import itertools

import numpy as np

#: Samples on either side of a burst that the cubic is fitted through.
CONTEXT = 4
#: Dropped frames near one burst that are placed (more are left as counted: rare and costly).
MAX_HOLES = 2


def place_held_frames(frames: np.ndarray, on_time: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """``frames`` (one body's frame indices, increasing) with each burst's held samples moved
    to the frames whose positions fit their neighbours best, where frames were lost just before
    the burst (so some may have been lost inside it). ``on_time``: which samples ended a burst
    (their frames are fixed by their stamps); ``positions`` [n, 3] in the same order."""
    out = np.asarray(frames, dtype=np.float64).copy()
    held = ~np.asarray(on_time, dtype=bool)
    n = len(out)
    if n < 2 * CONTEXT + 2 or not held.any():
        return out
    first = np.flatnonzero(held & np.r_[True, ~held[:-1]])
    last = np.flatnonzero(held & np.r_[~held[1:], True])
    for i0, i_end in zip(first, last, strict=True):
        if i0 == 0 or i_end + 1 >= n:
            continue
        holes = int(out[i0] - out[i0 - 1] - 1)
        if 1 <= holes <= MAX_HOLES:
            out[i0 : i_end + 1] -= _best_shifts(out, positions, int(i0), int(i_end) + 1, holes)
    return out


def _best_shifts(
    frames: np.ndarray, positions: np.ndarray, i0: int, i1: int, holes: int
) -> np.ndarray:
    """The shifts (frames earlier) of held samples ``i0:i1`` that fit a cubic through their
    neighbours best; the candidates keep the frames increasing (shifts non-increasing, at most
    ``holes``). All zeros (the count as it was) when the neighbours are not all tracked."""
    lo, hi = max(0, i0 - CONTEXT), min(len(frames), i1 + CONTEXT)
    idx = np.arange(lo, hi)
    p = positions[idx]
    zero = np.zeros(i1 - i0)
    if not np.isfinite(p).all():
        return zero
    burst = (idx >= i0) & (idx < i1)
    best, best_cost = zero, np.inf
    for combo in itertools.combinations_with_replacement(range(holes, -1, -1), i1 - i0):
        shifts = np.asarray(combo, dtype=np.float64)  # non-increasing by construction
        k = frames[idx].copy()
        k[burst] -= shifts
        k -= k.mean()
        basis = np.vander(k, 4)
        _, res, rank, _ = np.linalg.lstsq(basis, p, rcond=None)
        if rank < 4 or not len(res):
            return zero
        cost = float(res.sum())
        # ties (a body at rest) keep the count as it was: it comes first only if it is best
        if cost < best_cost - 1e-12 or (not shifts.any() and cost <= best_cost):
            best, best_cost = shifts, cost
    return best

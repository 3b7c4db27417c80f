"""Step 2 (paper Eq. 9): split a session at the datum into demonstration segments.

Before every demonstration the tool rests in its holder, a floor mark at ``datum_xy``. A sample is
"at the datum" when the effector's (x, y) lies within the box of half-widths ``tolerance_xy``;
a run of such samples lasting at least ``dwell_s`` is a rest, and each rest starts one
demonstration segment that lasts until the next rest begins (or the recording ends).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Segment:
    """One demonstration's share of the grid: indices ``[rest_start, end)``.

    ``rest_end`` is the first index after the rest run (the tool left the box, or moved on);
    ``last`` is True for the final segment of a recording (nothing follows it).
    """

    index: int
    rest_start: int
    rest_end: int
    end: int
    last: bool


def in_datum_box(
    positions: np.ndarray, datum_xy: tuple[float, float], tol_xy: tuple[float, float]
) -> np.ndarray:
    """Eq. 9 membership: |x - x_d| <= tol_x and |y - y_d| <= tol_y (NaN: not in the box)."""
    p = np.asarray(positions, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return (np.abs(p[:, 0] - datum_xy[0]) <= tol_xy[0]) & (
            np.abs(p[:, 1] - datum_xy[1]) <= tol_xy[1]
        )


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in ``mask`` as half-open index pairs ``(start, stop)``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def split_at_datum(
    positions: np.ndarray,
    dt: float,
    datum_xy: tuple[float, float],
    tol_xy: tuple[float, float],
    dwell_s: float,
) -> list[Segment]:
    """Eq. 9: demonstration segments of a session from the effector positions [N, 3] on the grid."""
    need = max(1, int(round(dwell_s / dt)))
    rests = [r for r in runs(in_datum_box(positions, datum_xy, tol_xy)) if r[1] - r[0] >= need]
    n = len(positions)
    segments = []
    for i, (a, b) in enumerate(rests):
        end = rests[i + 1][0] if i + 1 < len(rests) else n
        segments.append(Segment(i, a, b, end, last=i + 1 == len(rests)))
    return segments

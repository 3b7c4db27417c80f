"""Step 1 (paper Eq. 8): clean each body's samples and resample every body onto one time grid.

The paper forward-fills the last pose onto a common grid. We offer that (``method="ffill"``) and,
as the default, linear interpolation of positions with SLERP of orientations between the two
samples that bracket a grid time. Neither ever bridges a tracking gap longer than ``max_gap_s``:
grid points in such a gap are NaN, so later steps see the loss instead of an invented pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from mimic.recording.model import BodyTrack


@dataclass
class Grid:
    """Poses of every body on one uniform time grid (NaN rows: not tracked)."""

    times: np.ndarray  # [N] recording clock, s
    positions: dict[str, np.ndarray]  # role -> [N, 3]
    orientations: dict[str, np.ndarray]  # role -> [N, 4] (x, y, z, w)

    @property
    def dt(self) -> float:
        return float(self.times[1] - self.times[0]) if len(self.times) > 1 else 0.0


def clean_track(track: BodyTrack, keep_bursts: bool = False) -> tuple[BodyTrack, list[str]]:
    """Sorted, duplicate-free copy of ``track`` with zero/NaN poses marked lost, plus warnings.

    Drivers publish an all-zero pose (or a zero quaternion) when tracking is lost: those rows,
    and rows with a non-finite value, become NaN. Stamps out of order are sorted (stable), and of
    duplicated stamps the last sample is kept (the latest message for that instant).
    ``keep_bursts``: only samples equal in stamp *and* pose are duplicates; samples sharing a
    stamp with different poses are distinct frames delivered in one burst (arrival-time stamps)
    and are kept in order for the clock model to tell apart.
    """
    warnings: list[str] = []
    t = np.asarray(track.times, dtype=np.float64)
    p = np.array(track.positions, dtype=np.float64)
    q = np.array(track.orientations, dtype=np.float64)
    finite_t = np.isfinite(t)
    if not finite_t.all():
        warnings.append(f"{track.name}: {int((~finite_t).sum())} samples without a valid stamp")
        t, p, q = t[finite_t], p[finite_t], q[finite_t]
    if len(t) > 1 and np.any(np.diff(t) < 0):
        warnings.append(f"{track.name}: {int((np.diff(t) < 0).sum())} stamps out of order (sorted)")
        order = np.argsort(t, kind="stable")
        t, p, q = t[order], p[order], q[order]
    if len(t) > 1:
        dup = np.concatenate([t[1:] == t[:-1], [False]])  # keep the last of equal stamps
        if keep_bursts and dup.any():
            same = np.ones(len(t) - 1, dtype=bool)
            for a in (p, q):
                same &= np.all((a[1:] == a[:-1]) | (np.isnan(a[1:]) & np.isnan(a[:-1])), axis=1)
            dup &= np.concatenate([same, [False]])
        if dup.any():
            warnings.append(f"{track.name}: {int(dup.sum())} duplicate stamps (kept the last)")
            t, p, q = t[~dup], p[~dup], q[~dup]
    qnorm = np.linalg.norm(q, axis=1)
    lost = (
        ~np.isfinite(p).all(axis=1)
        | ~np.isfinite(q).all(axis=1)
        | np.all(p == 0.0, axis=1)
        | ~(qnorm > 1e-6)
    )
    n_zero = int((np.all(p == 0.0, axis=1) & np.isfinite(q).all(axis=1)).sum())
    if n_zero:
        warnings.append(f"{track.name}: {n_zero} all-zero poses treated as lost tracking")
    p[lost] = np.nan
    q[lost] = np.nan
    ok = ~lost
    q[ok] /= qnorm[ok, None]
    cleaned = BodyTrack(
        name=track.name,
        times=t,
        positions=p,
        orientations=q,
        source=track.source,
        format=track.format,
        topic=track.topic,
        msgtype=track.msgtype,
    )
    return cleaned, warnings


def make_grid(tracks: list[BodyTrack], rate_hz: float) -> np.ndarray:
    """Grid times covering every valid sample of ``tracks``, on multiples of 1/rate_hz.

    Aligning to multiples of the step keeps grids of different files comparable; times are
    computed as ``k / rate`` from integers, so the epoch-sized stamps lose no precision.
    """
    starts, ends = [], []
    for tr in tracks:
        v = tr.valid
        if v.any():
            starts.append(tr.times[v][0])
            ends.append(tr.times[v][-1])
    if not starts:
        return np.empty(0)
    k0 = int(np.ceil(min(starts) * rate_hz - 1e-6))
    k1 = int(np.floor(max(ends) * rate_hz + 1e-6))
    return np.arange(k0, k1 + 1, dtype=np.float64) / rate_hz


def resample_track(
    track: BodyTrack, grid: np.ndarray, method: str = "linear", max_gap_s: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 8: positions [N, 3] and orientations [N, 4] of a cleaned track at ``grid`` times.

    ``linear``: position lerp and orientation SLERP between the bracketing valid samples;
    ``ffill``: the last valid sample at or before the grid time. A grid time is NaN when it lies
    outside the track, or when the bracketing samples are more than ``max_gap_s`` apart (linear)
    or the last sample is older than ``max_gap_s`` (ffill).
    """
    n = len(grid)
    pos = np.full((n, 3), np.nan)
    quat = np.full((n, 4), np.nan)
    v = track.valid
    t = track.times[v]
    if len(t) == 0 or n == 0:
        return pos, quat
    p = track.positions[v]
    q = track.orientations[v]
    eps = 1e-7
    # index of the last sample at or before each grid time
    j = np.searchsorted(t, grid + eps, side="right") - 1
    if method == "ffill":
        ok = (j >= 0) & (grid - t[np.clip(j, 0, None)] <= max_gap_s + eps) & (grid <= t[-1] + eps)
        pos[ok] = p[j[ok]]
        quat[ok] = q[j[ok]]
        return pos, quat
    if method != "linear":
        raise ValueError(f"unknown resample method {method!r}")
    if len(t) == 1:
        ok = np.abs(grid - t[0]) <= eps
        pos[ok] = p[0]
        quat[ok] = q[0]
        return pos, quat
    inside = (grid >= t[0] - eps) & (grid <= t[-1] + eps)
    lo = np.clip(j, 0, len(t) - 2)
    gap = t[lo + 1] - t[lo]
    exact = inside & (np.abs(grid - t[np.clip(j, 0, None)]) <= eps)
    ok = inside & ((gap <= max_gap_s + eps) | exact)
    if not ok.any():
        return pos, quat
    g = np.clip(grid[ok], t[0], t[-1])
    w = ((g - t[lo[ok]]) / gap[ok])[:, None]
    pos[ok] = p[lo[ok]] * (1.0 - w) + p[lo[ok] + 1] * w
    quat[ok] = Slerp(t, Rotation.from_quat(q))(g).as_quat()
    return pos, quat


def resample_bodies(
    tracks: dict[str, BodyTrack],
    rate_hz: float = 100.0,
    method: str = "linear",
    max_gap_s: float = 0.1,
) -> Grid:
    """Eq. 8 for a whole recording: every cleaned track (role -> track) on one grid."""
    grid = make_grid(list(tracks.values()), rate_hz)
    positions, orientations = {}, {}
    for role, tr in tracks.items():
        positions[role], orientations[role] = resample_track(tr, grid, method, max_gap_s)
    return Grid(times=grid, positions=positions, orientations=orientations)

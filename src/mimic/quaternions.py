"""Quaternion helpers shared by every stage (x, y, z, w order, as SciPy and ROS)."""

from __future__ import annotations

import numpy as np


def normalize_quaternions(q: np.ndarray) -> np.ndarray:
    """Unit quaternions; non-finite or (near) zero-length rows become NaN (lost samples)."""
    q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    bad = ~np.isfinite(norm) | (norm < 1e-9)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = q / np.where(bad, 1.0, norm)
    out[bad[:, 0]] = np.nan
    return out


def continuous_hemisphere(q: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive valid quaternions lie in one hemisphere (q and -q are the same
    rotation; a sign flip mid-trajectory would look like a jump to anything that learns from it).

    The first valid sample keeps w >= 0; every later valid sample is flipped when its dot product
    with the previous valid sample is negative. NaN rows (lost tracking) are left as they are.
    """
    q = np.array(q, dtype=np.float64).reshape(-1, 4)
    valid = np.isfinite(q).all(axis=1)
    idx = np.flatnonzero(valid)
    if len(idx) == 0:
        return q
    v = q[idx]
    if v[0, 3] < 0:
        v[0] = -v[0]
    # sign of each sample relative to its predecessor; a cumulative product chains the flips
    dots = np.einsum("ij,ij->i", v[1:], v[:-1])
    step = np.where(dots < 0, -1.0, 1.0)
    sign = np.concatenate([[1.0], np.cumprod(step)])
    q[idx] = v * sign[:, None]
    return q

"""The flight fit on a real thrown ball (SOURCES.md section 4: the Qualisys ROS excerpt, 200 Hz
with dropped frames, published k = 0.009305 1/m): data our code did not make."""

from __future__ import annotations

import numpy as np
import pytest

from mimic import flight

PUBLISHED_K = 0.009305
RELEASE_S = 0.265  # SOURCES.md
PLANE_Z = 0.3


@pytest.fixture(scope="module")
def ball(real_dir):
    """Times (the unwrapped nsecs stamps, s) and positions of the free flight: from 10 ms after
    the release to the last sample above the floor contact."""
    path = real_dir / "qualisys_ros_ball_flight_200hz_excerpt.csv"  # require_real_recordings()
    d = np.loadtxt(path, delimiter=",", skiprows=1)
    ns = d[:, 0]
    t = (ns + 1e9 * np.concatenate([[0], np.cumsum(np.diff(ns) < 0)])) * 1e-9
    t -= t[0]
    p = d[:, 1:4]
    contact = int(np.argmin(p[:, 2]))  # the floor
    sel = np.arange(int(np.searchsorted(t, RELEASE_S + 0.01)), contact)
    return t[sel], p[sel]


def _observed_crossing(t, p, z):
    j = int(np.flatnonzero((p[:-1, 2] >= z) & (p[1:, 2] < z))[-1])
    w = (p[j, 2] - z) / (p[j, 2] - p[j + 1, 2])
    return (p[j] + w * (p[j + 1] - p[j]))[:2]


def _crossing(t, p, drag_k, head_s=0.3):
    head = t <= t[0] + head_s
    fit = flight.fit_drag_flight(t[head], p[head], drag_k=drag_k, k_bounds=(0.0, 1.0))
    return flight.descend_to_plane(fit.state, fit.k, PLANE_Z, h=0.005).point[:2], fit


def _resampled(t, p, rate=100.0):
    g = np.arange(np.ceil(t[0] * rate), np.floor(t[-1] * rate) + 1) / rate
    return g, np.column_stack([np.interp(g, t, p[:, i]) for i in range(3)])


def test_excerpt_is_uneven(ball):
    t, _ = ball
    gaps = np.diff(t)
    assert 5 <= int(np.sum(gaps > 0.0075)) <= 10  # about 8 dropped frames
    assert np.median(gaps) == pytest.approx(0.005, rel=1e-3)


def test_full_flight_identifies_the_published_k(ball):
    t, p = ball
    fit = flight.fit_drag_flight(t, p, k_bounds=(0.0, 1.0))
    assert PUBLISHED_K / 1.5 < fit.k < PUBLISHED_K * 1.5
    assert fit.k_std < 0.2 * fit.k
    assert fit.rms < 0.006  # SOURCES.md: 3.95 mm


def test_predicted_crossing_from_the_first_third_of_a_second(ball):
    t, p = ball
    obs = _observed_crossing(t, p, PLANE_Z)
    got, fit = _crossing(t, p, PUBLISHED_K)
    assert np.linalg.norm(got - obs) < 0.03
    free, free_fit = _crossing(t, p, None)
    assert np.linalg.norm(free - obs) < 0.08
    assert PUBLISHED_K / 4 < free_fit.k < PUBLISHED_K * 4
    # the standard error is of the order of the actual miss, not far below it
    sigma = flight.target_sigma_m(free_fit, PLANE_Z, h=0.005)
    assert 0.2 * np.linalg.norm(free - obs) < sigma < 5 * np.linalg.norm(free - obs)


def test_stamps_are_honoured(ball):
    """A fit on the raw uneven stamps agrees with one on the 100 Hz resampled flight; placing
    the same samples on a uniform grid (the old assumption) lands decimetres off."""
    t, p = ball
    tr, pr = _resampled(t, p)
    for k in (PUBLISHED_K, None):
        raw, _ = _crossing(t, p, k)
        res, _ = _crossing(tr, pr, k)
        assert np.linalg.norm(raw - res) < (0.01 if k else 0.02)
    uniform = t[0] + np.arange(len(t)) * float(np.median(np.diff(t)))
    bad, _ = _crossing(uniform, p, PUBLISHED_K)
    obs = _observed_crossing(t, p, PLANE_Z)
    assert np.linalg.norm(bad - obs) > 0.08

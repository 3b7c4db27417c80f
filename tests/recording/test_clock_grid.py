"""Grid-stamped delivery: a driver that publishes ~25 poses a second and stamps each with the
10 ms grid tick where it first appeared writes stamps whose remainders modulo 10 ms are zero and
gaps of 10-50 ms. No camera lattice made them: the clock is the grid's (stamps kept, half a step
earlier, timing noise step/sqrt(12)), never a lattice with phantom dropped frames. Camera
lattices, even ones whose stamps were rounded to a fine grid, keep their lattice. Every case is
written to a real bag (epoch-sized stamps, nanosecond fields) and read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mimic.recording import read_recording
from mimic.recording.clock import analyse_clock, recover_capture_clock, stamp_grid
from mimic.recording.model import BodyTrack
from mimic.recording.rosbag_write import write_bag

EPOCH = 1_657_107_683.0
NAMES = ("/mocap_node/TrashPickup/Odom", "/mocap_node/Bottle/Odom", "/mocap_node/CatchNet/Odom")


def _publications(rng: np.random.Generator, seconds: float) -> np.ndarray:
    """A driver's publication times (s from 0): every 40 or 50 ms, now and then a second pose
    10 ms after one (the independent generator's ``--paper bag`` regime)."""
    pub, t = [], 0.0
    while t < seconds:
        pub.append(t)
        if rng.random() < 0.15:
            pub.append(t + 0.01)
        t += float(rng.choice([0.04, 0.05], p=[0.6, 0.4]))
    return np.array(pub)


def _moving(times: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
    t = times - times[0]
    pos = np.stack([np.sin(2 * t + j), np.cos(3 * t), 0.5 + 0.1 * np.sin(t + j)], axis=1)
    return pos, np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))


def _bag(tmp_path: Path, name: str, stamps: list[np.ndarray]) -> dict[str, BodyTrack]:
    """Write one topic per stamp array to a ROS 1 bag and read the tracks back."""
    tracks = [BodyTrack(NAMES[j], s, *_moving(s, j), topic=NAMES[j]) for j, s in enumerate(stamps)]
    path = tmp_path / name
    write_bag(path, tracks)
    return dict(read_recording(path).bodies)


def _windows(stamps: np.ndarray, every_s: float = 8.0, open_s: float = 1.5) -> np.ndarray:
    """The stamps inside 1.5 s windows every 8 s (the untracked time between cut out)."""
    return stamps[(stamps - stamps[0]) % every_s < open_s]


@pytest.mark.parametrize("seed, windowed", [(1, False), (2, True), (3, True)])
def test_grid_stamped_delivery_is_the_grids_clock_not_a_lattice(tmp_path, seed, windowed):
    rng = np.random.default_rng(seed)
    pub = _publications(rng, 120.0)
    stamps = np.ceil(pub / 0.01) * 0.01 + EPOCH  # the grid row where each pose first appeared
    if windowed:
        stamps = _windows(stamps)
    tracks = _bag(tmp_path, "grid.bag", [stamps] * 3)
    got = next(iter(tracks.values())).times
    assert np.max(np.abs(got - stamps)) < 1e-6  # the bag's nanosecond stamps, read back
    step = stamp_grid([tr.times for tr in tracks.values()])
    assert step == pytest.approx(0.01, abs=1e-7)
    out, report = recover_capture_clock(tracks)
    assert report.kind == "grid" and report.grid_step_s == pytest.approx(0.01, abs=1e-7)
    assert report.drift_ppm is None and report.dropped_frames == 0
    assert report.jitter_s == pytest.approx(0.01 / np.sqrt(12), rel=1e-4)  # the quantisation
    assert report.rate_hz == pytest.approx(len(pub) / pub[-1], rel=0.1)  # distinct poses
    line = report.describe()
    assert "10 ms grid" in line and "distinct poses" in line and "dropped" not in line, line
    assert "moved half a step earlier" in report.action
    for name, tr in out.items():  # the stamps kept, each moved half a step earlier
        np.testing.assert_allclose(tr.times, tracks[name].times - 0.005, atol=1e-9)
    # as configured, the stamps are kept as they are
    kept, rep = recover_capture_clock(tracks, "stamps")
    np.testing.assert_array_equal(kept[NAMES[0]].times, tracks[NAMES[0]].times)


def test_grid_with_a_phase_and_an_odd_stamp_is_still_a_grid(tmp_path):
    rng = np.random.default_rng(4)
    pub = _publications(rng, 60.0)
    stamps = np.ceil(pub / 0.004) * 0.004 + EPOCH + 0.0013  # a 4 ms grid off the whole second
    odd = stamps.copy()
    odd[len(odd) // 2] += 0.0017  # one message stamped off the grid
    tracks = _bag(tmp_path, "phase.bag", [stamps, odd, stamps])
    report, fits = analyse_clock(list(tracks.values()))
    assert report.kind == "grid" and report.grid_step_s == pytest.approx(0.004, abs=1e-7)


@pytest.mark.parametrize(
    "rate, rounding",
    [(100.0, None), (120.0, None), (240.0, None), (120.0, 1e-3), (100.0, 1e-4), (360.0, 1e-6)],
)
def test_a_camera_lattice_stays_a_lattice_even_rounded_to_a_fine_grid(tmp_path, rate, rounding):
    """Exposure stamps with 1 % of frames dropped; some rounded (a 120 Hz lattice rounded to the
    millisecond lies on a 1 ms grid, 8 steps a frame: the lattice still explains it better)."""
    rng = np.random.default_rng(int(rate))
    frames = np.arange(int(60 * rate))
    stamps = []
    for _ in range(3):
        s = frames[rng.random(len(frames)) > 0.01] / rate + EPOCH
        stamps.append(np.round(s / rounding) * rounding if rounding else s)
    tracks = _bag(tmp_path, "lattice.bag", stamps)
    out, report = recover_capture_clock(tracks)
    # (rounding to a millisecond scatters a 120 Hz lattice's stamps by more than an exposure
    # clock's jitter: it reads as arrival stamps, snapped to the lattice all the same)
    assert report.kind in ("exposure", "arrival") and report.grid_step_s is None, report.describe()
    assert report.kind == "exposure" or rounding == 1e-3
    assert report.rate_hz == pytest.approx(rate, rel=1e-5)
    assert "capture clock" in report.action

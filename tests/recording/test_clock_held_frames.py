"""Arrival stamps whose bursts sit next to dropped frames: the capture clock must place every
sample of a moving body on its own frame (a sample placed a frame late during a throw reads as
the object leaving the hand and coming back)."""

import numpy as np

from mimic.recording.clock import recover_capture_clock
from mimic.recording.held_frames import place_held_frames
from mimic.recording.model import BodyTrack

RATE = 60.0


def _bursty(rng, frames, drop=0.02):
    """Kept frame numbers and their arrival stamps: bursts of 1-3 kept frames delivered with the
    last one's capture time plus 1-4 ms of latency (so a drop can fall inside a burst)."""
    kept = frames[rng.random(len(frames)) > drop]
    arrive = np.empty(len(kept))
    i = 0
    while i < len(kept):
        n = int(rng.integers(1, 4))
        last = kept[min(i + n, len(kept)) - 1]
        m = len(arrive[i : i + n])
        arrive[i : i + n] = last / RATE + rng.uniform(0.001, 0.004) + np.arange(m) * 2e-5
        i += n
    return kept, np.maximum.accumulate(arrive)


def _swinging(k):
    """A body swinging at up to ~3 m/s (well above the noise: a frame is centimetres)."""
    t = k / RATE
    return np.stack([0.5 * np.sin(6.0 * t), 0.3 * np.cos(4.0 * t), 0.2 * np.sin(5.0 * t)], axis=1)


def test_every_sample_of_a_moving_body_lands_on_its_own_frame():
    rng = np.random.default_rng(7)
    frames = np.arange(int(120 * RATE))
    tracks, truth = {}, {}
    for name in ("hand", "bottle", "net"):
        kept, stamps = _bursty(rng, frames)
        pos = _swinging(kept) + rng.normal(0, 4e-4, (len(kept), 3))
        quat = np.tile([0, 0, 0, 1.0], (len(kept), 1))
        tracks[name] = BodyTrack(name, stamps, pos, quat)
        truth[name] = kept / RATE
    out, report = recover_capture_clock(tracks)
    assert report.kind == "arrival"
    for name, tr in out.items():
        err = tr.times - truth[name]
        off = np.abs(err - np.median(err)) > 0.25 / RATE
        assert off.sum() == 0, (name, int(off.sum()), np.flatnonzero(off)[:5])


def test_a_frame_dropped_inside_a_burst_moves_the_samples_before_it():
    # frames 0..9 on time, then frame 11 held and 13 on time (12 dropped inside the burst,
    # 10 dropped before it); the count alone would put 11 at 12
    k_true = np.r_[np.arange(10), 11, 13, np.arange(14, 24)].astype(float)
    counted = np.r_[np.arange(10), 12, 13, np.arange(14, 24)].astype(float)
    on = np.ones(len(k_true), bool)
    on[10] = False
    pos = _swinging(k_true)
    np.testing.assert_array_equal(place_held_frames(counted, on, pos), k_true)
    # a body at rest gives no reason to move them
    still = np.zeros((len(k_true), 3))
    np.testing.assert_array_equal(place_held_frames(counted, on, still), counted)

"""A static body is static, not missing: a forward fill repeats every body at once, so a body
whose exact repeats do not follow that pattern (it never moves at all, or it repeats where the
others delivered a new pose: a still net exported with rounding) keeps its samples, while the
moving bodies of the same grid lose their fill. Written to real files and read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mimic.recording import read_recording
from mimic.recording.model import BodyTrack
from mimic.recording.paper_csv import write_paper_csv
from mimic.recording.rosbag_write import write_bag
from mimic.recording.stale import drop_fill_repeats

EPOCH = 1_654_500_000.0
Q = np.tile([0.0, 0.0, 0.0, 1.0], (1, 1))


def _filled_grid(seed: int, seconds: float = 6.0) -> tuple[np.ndarray, np.ndarray]:
    """A 100 Hz grid and, per row, the index of the newest pose (a new one every 40-50 ms)."""
    rng = np.random.default_rng(seed)
    rows = np.arange(int(seconds * 100)) * 0.01 + EPOCH
    new = np.zeros(len(rows), dtype=bool)
    i = 0
    while i < len(rows):
        new[i] = True
        i += int(rng.choice([4, 5]))
    return rows, np.cumsum(new) - 1


def _swing(k: np.ndarray, j: int) -> np.ndarray:
    t = 0.045 * k
    return np.stack([np.sin(2 * t + j), np.cos(3 * t), 0.6 + 0.1 * np.sin(t)], axis=1)


def _read(path: Path) -> dict[str, BodyTrack]:
    return dict(read_recording(path).bodies)


def test_a_still_net_beside_a_forward_fill_keeps_its_samples(tmp_path):
    rows, pose = _filled_grid(1)
    n = len(rows)
    fresh_rows = np.r_[True, np.diff(pose) > 0]
    tool = BodyTrack("TrashPickup", rows, _swing(pose, 0), np.repeat(Q, n, 0))
    # the bottle lost for 0.5 s, its last pose held meanwhile (at the fresh rows too)
    frozen = np.minimum(pose, np.where(np.arange(n) >= 300, pose[300], n))
    frozen[350:] = pose[350:]
    bottle = BodyTrack("Bottle", rows, _swing(frozen, 1), np.repeat(Q, n, 0))
    still = BodyTrack(
        "CatchNet", rows, np.tile([0.1362, -2.3459, 0.04], (n, 1)), np.repeat(Q, n, 0)
    )
    path = tmp_path / "demo.csv"
    write_paper_csv(path, [tool, bottle, still])
    out = drop_fill_repeats(_read(path))
    tr, rep = out["TrashPickup"]  # the fill goes: one sample per new pose
    assert rep.filled and len(tr.times) == fresh_rows.sum()
    np.testing.assert_allclose(tr.times, rows[fresh_rows], atol=1e-6)
    tr, rep = out["Bottle"]  # frozen while lost: still a fill's repeats, dropped
    new_bottle = np.r_[True, np.diff(frozen) != 0]
    assert rep.filled and len(tr.times) == new_bottle.sum() < fresh_rows.sum()
    tr, rep = out["CatchNet"]  # never moves: every sample kept, no fill reported
    assert not rep.filled and len(tr.times) == n


def test_a_still_net_in_a_bag_of_distinct_poses_keeps_every_message(tmp_path):
    rows, pose = _filled_grid(2)
    keep = np.r_[True, np.diff(pose) > 0]
    t, k = rows[keep], pose[keep]  # a bag of the distinct poses only
    n = len(t)
    # one net constant, one rounded: its pose moves by one unit every ~20 messages
    level = np.c_[np.arange(n) // 20, np.zeros(n), np.zeros(n)] * 1e-4 + [0.1, -2.3, 0.04]
    tracks = [
        BodyTrack("/a/Tool", t, _swing(k, 0), np.repeat(Q, n, 0), topic="/a/Tool"),
        BodyTrack("/a/Bottle", t, _swing(k, 1), np.repeat(Q, n, 0), topic="/a/Bottle"),
        BodyTrack(
            "/a/Net", t, np.tile([0.1, -2.3, 0.04], (n, 1)), np.repeat(Q, n, 0), topic="/a/Net"
        ),
        BodyTrack("/a/Net2", t, level, np.repeat(Q, n, 0), topic="/a/Net2"),
    ]
    path = tmp_path / "s.bag"
    write_bag(path, tracks)
    out = drop_fill_repeats(_read(path))
    assert all(not rep.filled and len(tr.times) == n for tr, rep in out.values())


def test_a_lone_still_body_keeps_its_samples(tmp_path):
    rows, _ = _filled_grid(3)
    still = BodyTrack(
        "Net", rows, np.tile([0.5, 0.5, 0.0], (len(rows), 1)), np.repeat(Q, len(rows), 0)
    )
    path = tmp_path / "net.csv"
    write_paper_csv(path, [still])
    ((tr, rep),) = drop_fill_repeats(_read(path)).values()
    assert not rep.filled and len(tr.times) == len(rows)

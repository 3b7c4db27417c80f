"""The paper authors' regime from the independent generator (``shared/tools/independent_session.py
--paper bag|csv``), pre-processed with no config and judged against its truth:

* grid-stamped delivery (a bag of ~25 poses a second stamped on a 10 ms grid) is the grid's
  clock, not a camera lattice with phantom dropped frames;
* a net whose pose never changes (one constant pose, as a net exported with rounding writes)
  is static, not missing: its throws are kept, in a CSV beside a forward fill and in a bag.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mimic.preprocess import preprocess
from mimic.recording import read_recording
from mimic.recording.model import BodyTrack
from mimic.recording.rosbag_write import write_bag
from tests.conftest import REPO, in_ci

GENERATOR = REPO.parent / "shared" / "tools" / "independent_session.py"
POSE = ("position.x", "position.y", "position.z")
ROT = ("orientation.x", "orientation.y", "orientation.z", "orientation.w")


def _paper(tmp_path: Path, kind: str, seed: int, demos: int) -> tuple[Path, dict]:
    if not GENERATOR.exists():
        why = f"independent generator not found at {GENERATOR} (shared/tools beside the clone)"
        if in_ci():
            pytest.fail(why, pytrace=False)
        pytest.skip(why)
    out = tmp_path / f"paper-{kind}"
    cmd = [sys.executable, str(GENERATOR), str(out), "--paper", kind, "--seed", str(seed),
           "--demos", str(demos)]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True)
    truth = out / ("s.bag.truth.json" if kind == "bag" else "truth.json")
    return out, json.loads(truth.read_text())


def _score(demos, truth) -> dict[str, float]:
    """Valid throws lost, invalid ones kept, and the target error (m) of the kept valid ones."""
    terr, lost, bad = [], 0, 0
    for t in truth["demos"]:
        d = min(demos, key=lambda x: abs(x.start_time - t["start_time"]), default=None)
        found = d is not None and abs(d.start_time - t["start_time"]) < 0.3
        if t["status"] != "valid":
            bad += bool(found and d.ok)
        elif not (found and d.ok):
            lost += 1
        else:
            terr.append(float(np.linalg.norm(np.subtract(d.target[:2], t["target"][:2]))))
    return {"lost": lost, "bad_kept": bad, "target_median": float(np.median(terr))}


def test_a_grid_stamped_bag_is_the_grids_clock_and_keeps_its_throws(tmp_path):
    out, truth = _paper(tmp_path, "bag", seed=11, demos=6)
    res = preprocess([out / "s.bag"], figures=False)
    clock = res.summary["files"][0]["clock"]
    assert clock["kind"] == "grid" and clock["grid_step_s"] == pytest.approx(0.01, abs=1e-6)
    assert clock["jitter_s"] == pytest.approx(0.01 / np.sqrt(12), rel=1e-3)
    assert not any("frames dropped" in w for w in res.summary["warnings"])
    s = _score(res.demos, truth)
    assert s["bad_kept"] == 0 and s["lost"] <= 1, (s, [d.reason for d in res.demos if not d.ok])
    assert s["target_median"] <= 0.04, s


def test_a_constant_net_beside_a_forward_fill_keeps_the_throws(tmp_path):
    out, truth = _paper(tmp_path, "csv", seed=5, demos=6)
    files = sorted(out.glob("*.csv"))
    first = pd.read_csv(files[0])
    pose = {c: round(float(first[f"CatchNet.{c}"].median()), 4) for c in POSE}
    for f in files:  # one constant pose: every row of the net repeats the one before
        df = pd.read_csv(f)
        for c in (*POSE, *ROT):
            df[f"CatchNet.{c}"] = pose.get(c, 1.0 if c == "orientation.w" else 0.0)
        df.to_csv(f, index=False)
    res = preprocess(files, figures=False)
    assert not any("net_not_passed" in (d.reason or "") for d in res.demos)
    assert all(f["clock"]["kind"] == "filled" for f in res.summary["files"])
    s = _score(res.demos, truth)
    assert s["bad_kept"] == 0 and s["lost"] <= 1, (s, [d.reason for d in res.demos if not d.ok])


def test_a_constant_net_in_a_bag_keeps_the_throws(tmp_path):
    out, truth = _paper(tmp_path, "bag", seed=23, demos=6)
    rec = read_recording(out / "s.bag")
    net = truth["topics"]["net"]
    tracks = []
    for name, tr in rec.bodies.items():
        if name == net:  # the net's every message one constant pose
            p = np.tile(np.round(np.nanmedian(tr.positions, axis=0), 4), (len(tr.times), 1))
            tr = BodyTrack(name, tr.times, p, np.tile([0.0, 0.0, 0.0, 1.0], (len(p), 1)))
        tracks.append(BodyTrack(name, tr.times, tr.positions, tr.orientations, topic=name))
    path = tmp_path / "still-net.bag"
    write_bag(path, tracks)
    res = preprocess([path], figures=False)
    assert res.summary["files"][0]["clock"]["kind"] == "grid"
    assert not any("net_not_passed" in (d.reason or "") for d in res.demos)
    s = _score(res.demos, truth)
    assert s["bad_kept"] == 0 and s["lost"] <= 1, (s, [d.reason for d in res.demos if not d.ok])

"""Pre-processing in the regime of the paper authors' real session (issue 29), judged on the
independent generator's ``--paper csv|bag`` sessions (``shared/tools/independent_session.py``,
written without mimic's code) on seeds nobody tuned on, with no config:

* one window per CSV file of a forward-filled 100 Hz grid, or one bag of the distinct samples
  only with the windows separated by untracked time: the throws are kept, their targets and
  releases within the aims;
* the files of one call are one session: the drag is pooled over all their throws;
* a net body whose origin the catch never reaches (the tracked point stops short) still passes;
* an unexpected failure in one demonstration rejects that demonstration only (internal_error).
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
from tests.conftest import REPO, in_ci

GENERATOR = REPO.parent / "shared" / "tools" / "independent_session.py"


def _paper_session(tmp_path: Path, form: str, seed: int, demos: int) -> tuple[list[Path], dict]:
    """The generator's ``--paper FORM`` session: its input files and its truth."""
    if not GENERATOR.exists():
        why = f"independent generator not found at {GENERATOR} (shared/tools beside the clone)"
        if in_ci():
            pytest.fail(why, pytrace=False)
        pytest.skip(why)
    out = tmp_path / form
    cmd = [sys.executable, str(GENERATOR), str(out), "--paper", form, "--seed", str(seed),
           "--demos", str(demos)]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True)
    if form == "csv":
        return sorted(out.glob("*.csv")), json.loads((out / "truth.json").read_text())
    return [out / "s.bag"], json.loads((out / "s.bag.truth.json").read_text())


def _errors(demos, truth) -> tuple[int, list[float], list[float]]:
    """Valid throws kept, their target errors (m) and release errors (s) against the truth."""
    terr, rerr = [], []
    for t in truth["demos"]:
        d = min(demos, key=lambda x: abs(x.start_time - t["start_time"]))
        if t["status"] != "valid" or abs(d.start_time - t["start_time"]) > 1.0 or not d.ok:
            continue
        terr.append(float(np.linalg.norm(np.asarray(d.target) - t["target"])))
        rerr.append(abs(d.release_time - t["release_time"]))
    return len(terr), terr, rerr


@pytest.mark.parametrize(("form", "seed"), [("csv", 880_113), ("bag", 880_127)])
def test_the_real_sessions_regime_meets_the_aims_with_no_config(tmp_path, form, seed):
    paths, truth = _paper_session(tmp_path, form, seed, demos=12)
    res = preprocess(paths, figures=False)
    kept, terr, rerr = _errors(res.demos, truth)
    valid = sum(t["status"] == "valid" for t in truth["demos"])
    assert kept >= 0.9 * valid, res.summary["rejected"]
    assert np.median(terr) <= 0.03 and max(terr) <= 0.10, np.round(terr, 3)
    assert np.median(rerr) <= 0.025 and max(rerr) <= 0.08, np.round(rerr, 3)
    # every held offset is the bottle's own, 0.21 m below the tool (not another window's samples)
    offsets = np.array([d.extra["object_offset"] for d in res.demos if d.ok])
    np.testing.assert_allclose(offsets, [[0.012, 0.025, -0.204]] * len(offsets), atol=0.01)


def test_the_files_of_one_call_pool_their_drag(tmp_path):
    paths, truth = _paper_session(tmp_path, "csv", 880_131, demos=8)
    res = preprocess(paths, figures=False)
    session = res.summary["session"]
    assert session["recordings"] == len(paths) == 8
    assert session["drag_k"] is not None and 0.15 < session["drag_k"] < 0.5  # truth 0.25-0.35
    ks = {f["drag_k"] for f in res.summary["files"]}
    assert ks == {session["drag_k"]}  # one k for the session, not one per file
    np.testing.assert_allclose(session["held_offset_m"], [0.012, 0.025, -0.204], atol=0.01)


def test_a_catch_short_of_the_net_bodys_origin_passes_the_net(tmp_path):
    """The bottle stops 2 cm past the net's coordinate; the net body moved 6 cm further along
    the throw (-x), the catch now stops 4 cm short of it: still a throw that passed the net."""
    paths, truth = _paper_session(tmp_path, "csv", 880_141, demos=4)
    for p in paths:
        table = pd.read_csv(p)
        table["CatchNet.position.x"] -= 0.06
        table.to_csv(p, index=False)
    res = preprocess(paths, figures=False)
    assert "net_not_passed" not in res.summary["rejected"]
    kept, terr, _ = _errors(res.demos, truth)
    assert kept >= 3 and np.median(terr) <= 0.08  # four throws: a weakly pooled drag


def test_an_unexpected_failure_rejects_only_its_demonstration(tmp_path, monkeypatch):
    from mimic.preprocess import demo_targets

    paths, truth = _paper_session(tmp_path, "csv", 880_151, demos=4)
    real = demo_targets.fit_targets
    calls = {"n": 0}

    def flaky(d, *args, **kwargs):
        if d.info.id.endswith(paths[1].stem + ":000"):
            calls["n"] += 1
            raise ValueError("operands could not be broadcast together with shapes (19,3) (20,3)")
        return real(d, *args, **kwargs)

    monkeypatch.setattr(demo_targets, "fit_targets", flaky)
    res = preprocess(paths, figures=False, out=tmp_path / "ds")
    assert calls["n"] >= 1
    bad = [d for d in res.demos if d.extra.get("reason_code") == "internal_error"]
    assert len(bad) == 1 and bad[0].source == str(paths[1])
    assert "ValueError: operands could not be broadcast" in bad[0].reason
    assert "demo_targets.py" not in bad[0].reason and "test_real_regime.py" in bad[0].reason
    assert res.summary["rejected"] == {"internal_error": 1}
    assert res.summary["kept"] == 3
    written = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    codes = [d.get("reason_code") for d in written["demos"] if d["status"] != "ok"]
    assert codes == ["internal_error"]

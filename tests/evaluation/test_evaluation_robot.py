"""The whole chain as a metric (``mimic evaluate --robot``, issue 15 point 3): a tiny trained GRU's
rollouts -> ``plan --method throw`` -> MuJoCo; landing misses within 2 cm for planned throws, the
refusals counted by reason, never an exception for a throw that cannot be planned."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.dataset import load_dataset
from mimic.evaluation import METRIC_KEYS
from mimic.evaluation.robot_chain import ROBOT_KEYS, refusal_reason, robot_chain
from mimic.features import G

#: A planned throw (no jitter, the planner's compensated 30 ms delay) lands this close (m).
MISS_TOLERANCE = 0.02


@pytest.fixture(scope="module")
def session(throw_session) -> Path:
    """The small compact session of conftest (the one test_robot_throw plans on)."""
    return throw_session


@pytest.fixture(scope="module")
def run(tiny_gru_run) -> Path:
    """The tiny GRU of conftest, the one test_robot_throw lands in MuJoCo."""
    return tiny_gru_run


def test_evaluate_robot_writes_the_chain(session, run, tmp_path):
    out = tmp_path / "metrics.json"
    res = CliRunner().invoke(
        app,
        [
            "evaluate",
            str(run),
            "--dataset",
            str(session),
            "--split",
            "all",
            "--robot",
            "--robot-max",
            "3",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "per throw" in res.output
    data = json.loads(out.read_text())
    assert list(data) == [*METRIC_KEYS, "robot"]
    rob = data["robot"]
    assert list(rob) == list(ROBOT_KEYS)
    assert rob["method"] == "throw" and rob["n_demos"] == 3
    assert rob["gripper_delay_s"] == 0.03 and rob["gripper_jitter_s"] == 0.0
    assert "dataset median" in rob["drag_source"]
    assert rob["sim_drag"] == "demo"  # each demo's measured k flies in MuJoCo
    # every throw is planned or refused with a named reason
    assert rob["n_planned"] + sum(rob["refusals"].values()) == 3
    assert sum(rob["outcomes"].values()) == rob["n_planned"]
    assert rob["planned_share"] == pytest.approx(rob["n_planned"] / 3)
    assert all(k and not any(c.isdigit() for c in k) for k in rob["refusals"])
    assert rob["n_planned"] >= 1 and rob["n_landed"] >= 1
    assert 0 <= rob["miss_median"] <= rob["miss_worst"] < MISS_TOLERANCE
    assert rob["seconds_per_throw"] > 0
    per = pd.read_csv(tmp_path / "metrics_per_demo.csv")
    assert len(per) == 12 and "target_miss" in per.columns
    thrown, skipped = per.iloc[:3], per.iloc[3:]
    assert (skipped["robot_status"] == "skipped").all()
    landed = thrown[thrown["robot_status"] == "plane"]
    assert len(landed) == rob["n_landed"]
    assert np.isfinite(landed["robot_miss"]).all()
    assert (landed["robot_miss"] < MISS_TOLERANCE).all()
    assert landed["robot_miss"].max() == pytest.approx(rob["miss_worst"])
    k_demo = {d.id: d.extra.get("drag_k") for d in load_dataset(session).kept()}
    for _, row in landed.iterrows():
        assert row["robot_sim_k"] == pytest.approx(k_demo[row["demo"]], rel=1e-9)
        assert row["robot_plan_k"] == pytest.approx(rob["drag_k"])
    refused = thrown[thrown["robot_status"] == "refused"]
    assert len(refused) == sum(rob["refusals"].values())
    assert all(isinstance(m, str) and m for m in refused["robot_message"])


def test_unplannable_throw_is_counted_not_raised(session):
    """A rollout whose release never fires cannot be planned: counted and named, no exception;
    with nothing planned the misses are NaN (null in JSON)."""
    ds = load_dataset(session)
    demo = ds.kept()[0]
    feats = ds.sequence(demo.id).copy()
    feats[:, G] = 0.0
    res = robot_chain([feats], [demo.id], session, 0.01)
    s = res.summary
    assert s["n_demos"] == 1 and s["n_planned"] == 0 and s["planned_share"] == 0
    assert s["refusals"] == {"release output never exceeds the threshold": 1}
    assert math.isnan(s["miss_median"]) and math.isnan(s["miss_worst"])
    row = res.per_demo.iloc[0]
    assert row["robot_status"] == "refused" and "never exceeds" in row["robot_message"]


def test_refusal_reasons_are_short_and_number_free():
    cases = {
        "no throw within the limits: 3 release poses fast enough for the target (nearest the "
        "plan's release first) tried, each refused by the run-up or braking (most often: throw "
        "line: self-collision: the upper arm and the bottle come within -0.5 cm (clearance 0.5 "
        "cm))": "run-up or braking: self-collision",
        "no throw within the limits: 0 release poses fast enough for the target (nearest the "
        "plan's release first) tried, each refused by the run-up or braking (most often: throw "
        "line: the wrist 2 comes within -20.9 cm of the table (z = 0.000 m; clearance 2.0 cm))": (
            "run-up or braking: table clearance"
        ),
        "the release output never exceeds 0.5: nothing to throw": (
            "release output never exceeds the threshold"
        ),
        "--method throw needs the plan's target (the tx, ty, tz columns)": "no target in the plan",
        "no release pose within 0.15 m and 30 deg of the plan's release can throw to the target "
        "with every joint within 90% of its speed limit (4 poses solved by the exact velocity "
        "LP)": "target too far for the joint-speed limits",
        "braking: the bottle comes within 1.0 cm of the table (z = 0.000 m)": (
            "braking: table clearance"
        ),
        "no throw within the limits: 7 release poses are fast enough for the target, but every "
        "wind-up, run-up or braking tried (7 poses x 4 braking directions) breaks a limit (most "
        "often: hits the table)": "run-up or braking: table clearance",
        "out of reach: the farthest throw the UR5e can make toward the target (...) lands 2.31 m "
        "from its release; the target is 4.00 m away: 1.69 m too far. Move the robot base 1.74 m "
        "toward the target (mimic place) or aim closer": "target out of reach",
    }
    for message, label in cases.items():
        assert refusal_reason(message) == label
    unknown = "something new at 1.25 m and t = 3 s"
    assert refusal_reason(unknown) == "something new at # m and t = # s"


def test_bottle_with_k_and_bad_options():
    from mimic.errors import MimicError
    from mimic.evaluation.robot_chain import RobotChainOptions, bottle_with_k
    from mimic.physics import Bottle

    assert bottle_with_k(Bottle(), 0.123).drag_k == pytest.approx(0.123, rel=1e-12)
    assert bottle_with_k(Bottle(), 0.0).drag_k == 0.0
    for bad in ({"sim_drag": "air"}, {"gripper_delay_s": -0.01}, {"max_throws": 0}):
        with pytest.raises(MimicError):
            RobotChainOptions(**bad)

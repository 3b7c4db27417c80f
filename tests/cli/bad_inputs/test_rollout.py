"""Bad inputs to ``mimic rollout``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _just_outside,
    _pickle_bytes,
    _run_corrupt_json,
    _run_no_weights,
    _run_with,
    _user_folder,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("rollout-steps-huge", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "-1.6", "0.1", "-1.0", "--steps",
                    "100000000", "--out", str(d / "p.csv")],
      says=("--steps", "100000000"), mem=True),
    C("rollout-steps-negative", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "-1.6", "0.1", "-1.0", "--steps", "-3",
                    "--out", str(d / "p.csv")],
      says=("steps",)),
    C("rollout-target-far", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "1e6", "0", "-1", "--out",
                    str(d / "p.csv")],
      says=("target", "training", "--force")),
    C("rollout-target-far-forced", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "20", "0", "-1", "--force", "--out",
                    str(d / "p.csv")],
      code=0, says=("target", "training"), new=("p.csv",)),
    C("rollout-target-a-little-outside", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", *_just_outside(w), "--out",
                    str(d / "p.csv")],
      code=0, says=("target", "training"), new=("p.csv",)),
    C("rollout-target-nan", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "nan", "0", "-1", "--out",
                    str(d / "p.csv")],
      says=("target",)),
    C("rollout-zero-quaternion", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "-1.6", "0.1", "-1.0",
                    "--start-orientation", "0", "0", "0", "0", "--out", str(d / "p.csv")],
      says=("orientation",)),
    C("rollout-out-is-a-folder", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "-1.6", "0.1", "-1.0", "--out",
                    _user_folder(d)],
      says=("mine", "folder")),
    C("rollout-run-missing", "rollout",
      lambda w, d: ["rollout", str(d / "norun"), "--target", "-1.6", "0.1", "-1.0", "--out",
                    str(d / "p.csv")],
      says=("norun",)),
    C("rollout-run-json-corrupt", "rollout",
      lambda w, d: ["rollout", _run_corrupt_json(w, d), "--target", "-1.6", "0.1", "-1.0",
                    "--out", str(d / "p.csv")],
      says=("run.json", "corrupt")),
    C("rollout-run-format-version", "rollout",
      lambda w, d: ["rollout", _run_with(w, d, info=lambda i: i.update(format_version=7)),
                    "--target", "-1.6", "0.1", "-1.0", "--out", str(d / "p.csv")],
      says=("run.json", "version")),
    C("rollout-weights-pickled", "rollout",
      lambda w, d: ["rollout", _run_with(w, d, weights=_pickle_bytes()), "--target", "-1.6",
                    "0.1", "-1.0", "--out", str(d / "p.csv")],
      says=("weights.safetensors",)),
    C("rollout-weights-missing", "rollout",
      lambda w, d: ["rollout", _run_no_weights(w, d), "--target", "-1.6", "0.1", "-1.0",
                    "--out", str(d / "p.csv")],
      says=("weights.safetensors", "missing")),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

"""Bad inputs to ``mimic simulate``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _copy,
    _user_folder,
    _write,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("simulate-camera-rate-huge", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--camera-rate", "1e7"],
      says=("camera_rate_hz", "10000000"), mem=True),
    C("simulate-camera-rate-zero", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--camera-rate", "0"], says=("camera",)),
    C("simulate-camera-rate-nan", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--camera-rate", "nan"], says=("camera",)),
    C("simulate-demos-huge", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--demos", "100000000"],
      says=("--demos", "100000000"), mem=True),
    C("simulate-exists-no-force", "simulate",
      lambda w, d: ["simulate", str(_copy(w.bag, d / "s.bag"))], says=("s.bag", "--force")),
    C("simulate-force-over-user-file", "simulate",
      lambda w, d: ["simulate", str(_write(d / "notes.csv", "my notes\n")), "--force"],
      says=("notes.csv", "not a recording")),
    C("simulate-force-over-user-folder", "simulate",
      lambda w, d: ["simulate", _user_folder(d), "--force"], says=("mine", "not a recording")),
    C("simulate-bad-drag-k", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--drag-k", "abc"], says=("--drag-k", "abc")),
    C("simulate-bad-datum", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--datum", "1,2,3"], says=("--datum",)),
    C("simulate-bad-format", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--format", "vhs"], says=("vhs",)),
    C("simulate-bad-style", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--style", "sideways"], says=("sideways",)),
    C("simulate-bad-family", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--family", "nope"], says=("nope",)),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

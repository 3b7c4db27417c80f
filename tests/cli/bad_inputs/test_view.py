"""Bad inputs to ``mimic view``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import C, Case, World, _user_folder, check_case, command_of

# fmt: off
CASES: list[Case] = [
    C("view-a-plan-csv", "view",
      lambda w, d: ["view", str(w.plan), "--out", str(d / "p.rrd")],
      says=("Cartesian plan CSV", "`mimic view` shows")),
    C("view-missing", "view",
      lambda w, d: ["view", str(d / "none.json"), "--out", str(d / "p.rrd")],
      says=("none.json", "no such")),
    C("view-out-not-rrd", "view",
      lambda w, d: ["view", str(w.traj), "--out", str(d / "t.txt")], says=("t.txt", ".rrd")),
    C("view-out-is-a-folder", "view",
      lambda w, d: ["view", str(w.traj), "--out", _user_folder(d, "mine.rrd")],
      says=("mine.rrd", "folder")),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

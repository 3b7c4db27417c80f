"""Bad inputs to ``mimic export``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import C, Case, World, _user_folder, check_case, command_of

# fmt: off
CASES: list[Case] = [
    C("export-a-plan-csv", "export",
      lambda w, d: ["export", str(w.plan), "--out", str(d / "lr")],
      says=("not a mimic dataset", "Cartesian plan CSV")),
    C("export-missing", "export",
      lambda w, d: ["export", str(d / "none"), "--out", str(d / "lr")], says=("none", "no such")),
    C("export-unknown-format", "export",
      lambda w, d: ["export", str(w.ds), "--format", "rlds", "--out", str(d / "lr")],
      says=("--format", "lerobot")),
    C("export-over-a-user-folder", "export",
      lambda w, d: ["export", str(w.ds), "--out", _user_folder(d)],
      says=("mine", "not a LeRobot dataset")),
    C("export-into-the-dataset", "export",
      lambda w, d: ["export", str(w.ds), "--out", str(w.ds)], says=("is the input",)),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

"""Bad inputs to ``mimic place``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import C, Case, World, _user_folder, check_case, command_of

# fmt: off
CASES: list[Case] = [
    C("place-missing-dataset", "place",
      lambda w, d: ["place", str(d / "nods"), "--no-check"], says=("nods",)),
    C("place-not-a-dataset", "place",
      lambda w, d: ["place", _user_folder(d), "--no-check"], says=("dataset",)),
    C("place-out-is-a-folder", "place",
      lambda w, d: ["place", str(w.ds), "--out", _user_folder(d)], says=("mine", "folder")),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

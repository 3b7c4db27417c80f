"""Bad inputs to ``mimic demo``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _demo_folder,
    _user_folder,
    _write,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("demo-out-a-file", "demo",
      lambda w, d: ["demo", "--quick", "--out", str(_write(d / "demo-out", "x"))],
      says=("demo-out", "not a mimic demo folder")),
    C("demo-out-under-a-file", "demo",
      lambda w, d: ["demo", "--quick", "--out", str(_write(d / "f", "x") / "sub")],
      says=("f",)),
    C("demo-out-another-seeds-demo", "demo",
      lambda w, d: ["demo", "--quick", "--seed", "3", "--out", _demo_folder(d, seed=0)],
      says=("demo", "other settings", "seed 0 (asked 3)", "another --out")),
    C("demo-out-quick-over-a-full-demo", "demo",
      lambda w, d: ["demo", "--quick", "--out", _demo_folder(d, seed=0, quick=False)],
      says=("demo", "other settings", "compact_demos 50 (asked 24)")),
    C("demo-out-older-demo-without-settings", "demo",
      lambda w, d: ["demo", "--quick", "--out", _demo_folder(d, seed=None)],
      says=("demo", "settings unknown", "another --out")),
    C("demo-out-user-folder", "demo",
      lambda w, d: ["demo", "--quick", "--out", _user_folder(d)],
      says=("mine", "not a mimic demo")),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

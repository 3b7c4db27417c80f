"""Bad inputs to ``mimic report``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import C, Case, World, _results_csv, check_case, command_of

# fmt: off
CASES: list[Case] = [
    C("report-missing", "report",
      lambda w, d: ["report", str(d / "nosweep")], says=("nosweep",)),
    C("report-no-metric-columns", "report",
      lambda w, d: ["report", _results_csv(d, "run_id,status\na,ok\n"), "--out", str(d / "r")],
      says=("results.csv",)),
    C("report-empty-table", "report",
      lambda w, d: ["report", _results_csv(d, ""), "--out", str(d / "r")],
      says=("results.csv",)),
    C("report-unknown-metric", "report",
      lambda w, d: ["report", _results_csv(d, "run_id,status\na,ok\n"), "--metric", "vibes",
                    "--out", str(d / "r")],
      says=()),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

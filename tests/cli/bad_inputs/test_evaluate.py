"""Bad inputs to ``mimic evaluate``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _all_val,
    _ds_with,
    _other_session_ds,
    _user_folder,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("evaluate-run-missing", "evaluate",
      lambda w, d: ["evaluate", str(d / "norun"), "--dataset", str(w.ds)], says=("norun",)),
    C("evaluate-dataset-missing", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", str(d / "nods")], says=("nods",)),
    C("evaluate-dataset-not-a-dataset", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", _user_folder(d)],
      says=("mine", "dataset")),
    C("evaluate-bad-split", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", str(w.ds), "--split", "test"],
      says=("test",)),
    # the dataset and split are checked against run.json (issue 21, item 9)
    C("evaluate-val-resplit-same-id", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", _ds_with(w, d, meta=_all_val())],
      says=("ds", "'val' demonstrations", "training demonstrations", "train_demos", "--split all")),
    C("evaluate-val-resplit-new-id", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset",
                    _ds_with(w, d, meta=_all_val(new_id="0123456789abcdef"))],
      says=("ds", "training demonstrations", "train_demos")),
    C("evaluate-resplit-split-all", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset",
                    _ds_with(w, d, meta=_all_val(new_id="0123456789abcdef")), "--split", "all"],
      code=0, says=("ds", "0123456789abcdef", "not the one", "run", "another dataset's 'all'"),
      new=("ds",)),
    C("evaluate-another-sessions-dataset", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", _other_session_ds(d)],
      code=0, says=("other", "is not the one", "run", "not the run's val metrics"),
      new=("other", "other.bag", "other.bag.truth.json")),
    C("evaluate-out-is-a-folder", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", str(w.ds), "--out", _user_folder(d)],
      says=("mine", "folder")),
    C("evaluate-csv-beside-is-a-folder", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", str(w.ds), "--out",
                    str(Path(_user_folder(d, "m_per_demo.csv")).with_name("m.json"))],
      says=("m_per_demo.csv", "folder")),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

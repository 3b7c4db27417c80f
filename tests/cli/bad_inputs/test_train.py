"""Bad inputs to ``mimic train``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _copy,
    _ds_corrupt_json,
    _ds_no_steps,
    _ds_with,
    _set,
    _text_cell,
    _user_folder,
    _write,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("train-hidden-huge", "train",
      lambda w, d: ["train", str(w.ds), "--hidden", "200000", "--epochs", "1",
                    "--out", str(d / "r")],
      says=("hidden", "200000"), mem=True),
    # an existing run is replaced only with --overwrite (it would lose its evaluation, issue 21)
    C("train-out-existing-run", "train",
      lambda w, d: ["train", str(w.ds), "--epochs", "1", "--out", str(_copy(w.run, d / "r"))],
      says=("already exists", "--overwrite")),
    C("train-hidden-zero", "train",
      lambda w, d: ["train", str(w.ds), "--hidden", "0", "--out", str(d / "r")],
      says=("hidden",)),
    C("train-epochs-zero", "train",
      lambda w, d: ["train", str(w.ds), "--epochs", "0", "--out", str(d / "r")],
      says=("epochs",)),
    C("train-lr-nan", "train",
      lambda w, d: ["train", str(w.ds), "--lr", "nan", "--out", str(d / "r")], says=("lr",)),
    C("train-model-unknown", "train",
      lambda w, d: ["train", str(w.ds), "--model", "transformer9", "--out", str(d / "r")],
      says=("transformer9",)),
    C("train-out-user-folder", "train",
      lambda w, d: ["train", str(w.ds), "--epochs", "1", "--out", _user_folder(d)],
      says=("mine", "not a mimic run")),
    C("train-out-the-dataset", "train",
      lambda w, d: ["train", (ds := str(_copy(w.ds, d / "ds"))), "--epochs", "1", "--out", ds],
      says=("ds", "is the input")),
    C("train-out-a-file", "train",
      lambda w, d: ["train", str(w.ds), "--out", str(_write(d / "r.txt", "x"))],
      says=("r.txt", "not a mimic run")),
    C("train-dataset-missing", "train",
      lambda w, d: ["train", str(d / "nods"), "--out", str(d / "r")], says=("nods",)),
    C("train-dataset-not-a-dataset", "train",
      lambda w, d: ["train", _user_folder(d), "--out", str(d / "r")],
      says=("mine", "not a mimic dataset")),
    C("train-dataset-json-corrupt", "train",
      lambda w, d: ["train", _ds_corrupt_json(w, d), "--out", str(d / "r")],
      says=("dataset.json",)),
    C("train-dataset-no-demos", "train",
      lambda w, d: ["train", _ds_with(w, d, meta=lambda m: m.pop("demos")), "--out",
                    str(d / "r")],
      says=("dataset.json", "demos")),
    C("train-dataset-no-id", "train",
      lambda w, d: ["train", _ds_with(w, d, meta=lambda m: m.pop("dataset_id")), "--out",
                    str(d / "r")],
      says=("dataset.json", "dataset_id")),
    C("train-dataset-schema-version", "train",
      lambda w, d: ["train", _ds_with(w, d, meta=lambda m: m.update(schema_version=99)),
                    "--out", str(d / "r")],
      says=("dataset.json", "schema_version")),
    C("train-steps-missing-column", "train",
      lambda w, d: ["train", _ds_with(w, d, steps=lambda s: s.drop(columns=["qw"])),
                    "--out", str(d / "r")],
      says=("steps.parquet", "qw")),
    C("train-steps-text-cell", "train",
      lambda w, d: ["train", _ds_with(w, d, steps=_text_cell),
                    "--out", str(d / "r")],
      says=("steps.parquet", "x")),
    C("train-steps-nan", "train",
      lambda w, d: ["train", _ds_with(w, d, steps=lambda s: _set(s, 5, "y", np.nan)),
                    "--out", str(d / "r")],
      says=("steps.parquet", "NaN")),
    C("train-steps-row-lost", "train",
      lambda w, d: ["train", _ds_with(w, d, steps=lambda s: s.drop(index=7)), "--out",
                    str(d / "r")],
      says=("steps.parquet", "rows lost")),
    C("train-steps-missing", "train",
      lambda w, d: ["train", _ds_no_steps(w, d), "--out", str(d / "r")],
      says=("steps.parquet", "missing")),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

"""Bad inputs to ``mimic sweep``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _named_dataset_spec,
    _spec,
    _sweep_spec,
    _write,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("sweep-spec-missing", "sweep",
      lambda w, d: ["sweep", str(d / "none.toml"), "--out", str(d / "o")],
      says=("none.toml",)),
    C("sweep-spec-typo", "sweep",
      lambda w, d: ["sweep", _spec(d, _sweep_spec(w, extra="gird = { hidden = [8] }\n")),
                    "--out", str(d / "o")],
      says=("spec.toml", "gird")),
    C("sweep-epochs-text", "sweep",
      lambda w, d: ["sweep", _spec(d, _sweep_spec(w, settings='model = "gru", epochs = "three"')),
                    "--out", str(d / "o")],
      says=("spec.toml", "epochs")),
    C("sweep-unknown-setting", "sweep",
      lambda w, d: ["sweep", _spec(d, _sweep_spec(w, settings='model = "gru", hiden = 8')),
                    "--out", str(d / "o")],
      says=("hiden",)),
    C("sweep-spec-nested-too-deeply", "sweep",
      lambda w, d: ["sweep", _spec(d, "a = " + "[" * 3000 + "1" + "]" * 3000 + "\n"), "--out",
                    str(d / "o")],
      says=("spec.toml", "nested too deeply")),
    C("sweep-grid-a-million-runs", "sweep",
      lambda w, d: ["sweep", _spec(d, _sweep_spec(w, extra="grid = { seed = ["
                                                   + ", ".join(map(str, range(1000)))
                                                   + "], hidden = ["
                                                   + ", ".join(map(str, range(8, 1008)))
                                                   + "] }\n")), "--out", str(d / "o")],
      says=("spec.toml", "1e+06 runs", "100000"), mem=True),
    C("sweep-spec-binary", "sweep",
      lambda w, d: ["sweep", str(_write(d / "spec.toml", bytes(range(256)))), "--out",
                    str(d / "o")],
      says=("spec.toml",)),
    # names from a spec are single path components: nothing is written outside --out (issue 21)
    C("sweep-dataset-name-climbs-out", "sweep",
      lambda w, d: ["sweep", _spec(d, _named_dataset_spec("../../../X")), "--out",
                    str(d / "o")],
      says=("spec.toml", "../../../X", "path separator")),
    C("sweep-dataset-name-absolute", "sweep",
      lambda w, d: ["sweep", _spec(d, _named_dataset_spec(str(d / "abs"))), "--out",
                    str(d / "o")],
      says=("spec.toml", "dataset name", "path separator")),
    C("sweep-dataset-name-dotdot", "sweep",
      lambda w, d: ["sweep", _spec(d, _named_dataset_spec("..")), "--out", str(d / "o")],
      says=("spec.toml", "'..'", "starts with")),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

"""Bad inputs to ``mimic inspect``: its part of the catalogue. What every case asserts, and the
shared inputs it reads, are in catalogue.py beside this file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.bad_inputs.catalogue import (
    C,
    Case,
    World,
    _bag_with,
    _header_byte,
    _header_word,
    _motive_frame,
    _one_stamp,
    _rotation_zero,
    _truncate,
    _user_folder,
    _write,
    _zero_quaternions,
    check_case,
    command_of,
)

# fmt: off
CASES: list[Case] = [
    C("inspect-unknown-suffix", "inspect",
      lambda w, d: ["inspect", str(_write(d / "notes.txt", "hello"))],
      says=("notes.txt", "unknown recording format")),
    C("inspect-missing-file", "inspect",
      lambda w, d: ["inspect", str(d / "nope.bag")], says=("nope.bag", "no such")),
    C("inspect-truncated-bag", "inspect",
      lambda w, d: ["inspect", str(_truncate(w.bag, d / "cut.bag", 0.5))], says=("cut.bag",)),
    C("inspect-empty-csv", "inspect",
      lambda w, d: ["inspect", str(_write(d / "empty.csv", ""))], says=("empty.csv",)),
    C("inspect-binary-csv", "inspect",
      lambda w, d: ["inspect", str(_write(d / "bin.csv", bytes(range(256)) * 8))],
      says=("bin.csv",)),
    C("inspect-garbage-c3d", "inspect",
      lambda w, d: ["inspect", str(_write(d / "junk.c3d", b"\x00\x01garbage" * 50))],
      says=("junk.c3d",)),
    C("inspect-truncated-c3d", "inspect",
      lambda w, d: ["inspect", str(_truncate(w.c3d, d / "cut.c3d", 0.4))],
      says=("cut.c3d", "frames")),
    # a crafted C3D made ezc3d crash the process (rc 139 / 135, issue 21): one error line now
    C("inspect-c3d-rotation-start-zero-cut", "inspect",
      lambda w, d: ["inspect", str(_rotation_zero(w, d, 0.5))],
      says=("rot0.c3d", "c3d"), mem=True),
    C("inspect-c3d-data-start-zero", "inspect",
      lambda w, d: ["inspect", str(_header_word(w, d, 8, 0))],
      says=("hdr.c3d", "DATA_START"), mem=True),
    C("inspect-c3d-param-block-in-header", "inspect",
      lambda w, d: ["inspect", str(_header_byte(w, d, 0, 1))],
      says=("hdr.c3d", "parameter section"), mem=True),
    # sizes from a header or a stamp are bounded before allocating (issue 21)
    C("inspect-bag-stamp-shifted-1e7", "inspect",
      lambda w, d: ["inspect", str(_bag_with(w, d, "j.bag", _one_stamp(shift=1e7)))],
      code=0, new=("j.bag",), mem=True),
    C("inspect-motive-frame-2e9", "inspect",
      lambda w, d: ["inspect", str(_motive_frame(w, d, 2_000_000_000))],
      code=0, mem=True),
    C("inspect-folder-not-a-bag", "inspect",
      lambda w, d: ["inspect", _user_folder(d)], says=("mine",)),
    C("inspect-batch-one-bad", "inspect",
      lambda w, d: ["inspect", str(_write(d / "bad.bag", b"not a bag")), str(w.csv)],
      says=("bad.bag",), stdout=("Bottle",)),
    C("inspect-zero-quaternions-not-tracked", "inspect",
      lambda w, d: ["inspect", "--json", str(_bag_with(w, d, "zq.bag", _zero_quaternions))],
      code=0, new=("zq.bag",), stdout=('"nan": 10',)),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    assert case.cmd == command_of(__file__), f"{case.id} belongs in the file of {case.cmd}"
    check_case(case, world, world_snapshot, tmp_path)

"""The evaluation tests' tiny dataset (``tests.helpers.evaluation``) checked itself: it round-trips
through the real dataset writer with the splits and the different lengths the tests rely on."""

from __future__ import annotations

from tests.helpers.evaluation import tiny_dataset


def test_tiny_dataset_round_trips(tmp_path):
    ds = tiny_dataset(tmp_path / "ds")
    assert len(ds.kept("val")) == 2 and len(ds.kept("train")) == 4
    assert len({len(s) for s in ds.sequences()}) > 1  # different lengths: padding is exercised

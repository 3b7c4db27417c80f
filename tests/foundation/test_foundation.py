"""Package, dataset and plan file round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.dataset import DemoInfo, load_dataset, write_dataset
from mimic.errors import DatasetError
from mimic.plan import plan_from_features, read_plan_csv, write_plan_csv


def _seq(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    f = rng.normal(size=(n, 12))
    f[:, 0] = np.arange(n) / 100
    return f


def test_cli_help_and_version() -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["--help"])
    assert res.exit_code == 0 and "Usage" in res.output
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and "mimic" in res.output


def test_dataset_round_trip(tmp_path) -> None:
    demos = [
        DemoInfo(
            id="a:000",
            source="a.bag",
            start_time=1.0,
            release_time=1.5,
            split="train",
            target=[1.0, 2.0, 0.0],
        ),
        DemoInfo(id="a:001", source="a.bag", status="rejected", reason="no release"),
        DemoInfo(id="a:002", source="a.bag", start_time=9.0, release_time=9.4, split="val"),
    ]
    seqs = {"a:000": _seq(30, 0), "a:002": _seq(17, 1)}
    ds = write_dataset(tmp_path / "ds", demos, seqs, {"rate_hz": 100})
    again = load_dataset(tmp_path / "ds")
    assert again.dataset_id == ds.dataset_id
    assert [d.id for d in again.kept("train")] == ["a:000"]
    assert [d.id for d in again.kept("all")] == ["a:000", "a:002"]
    np.testing.assert_array_equal(again.sequence("a:002"), seqs["a:002"])
    meta = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    assert meta["demos"][1]["reason"] == "no release"
    with pytest.raises(DatasetError, match="already exists"):
        write_dataset(tmp_path / "ds", demos, seqs, {"rate_hz": 100})
    with pytest.raises(DatasetError, match="not a mimic dataset"):
        load_dataset(tmp_path)


def test_plan_csv_round_trip(tmp_path) -> None:
    f = _seq(25, 3)
    plan = plan_from_features(f)
    write_plan_csv(plan, tmp_path / "p.csv")
    back = read_plan_csv(tmp_path / "p.csv")
    np.testing.assert_allclose(back.positions, f[:, 1:4], rtol=1e-8)
    np.testing.assert_allclose(back.target, f[0, 9:12], rtol=1e-8)
    assert back.release_index(0.5) == plan.release_index(0.5)


def test_strict_config_rejects_unknown_keys(tmp_path) -> None:
    from mimic.config import StrictModel, load_toml_model
    from mimic.errors import ConfigError

    class Section(StrictModel):
        rate_hz: float = 100.0

    class Top(StrictModel):
        resample: Section = Section()

    assert load_toml_model(None, Top).resample.rate_hz == 100.0
    good = tmp_path / "good.toml"
    good.write_text("[resample]\nrate_hz = 50\n")
    assert load_toml_model(good, Top).resample.rate_hz == 50.0
    bad = tmp_path / "bad.toml"
    bad.write_text("[resample]\nrate_hx = 50\n")
    with pytest.raises(ConfigError, match="resample.rate_hx"):
        load_toml_model(bad, Top)


def test_preprocess_creates_missing_parent_folders(tmp_path) -> None:
    from mimic.mocap_sim import simulate_to_file
    from mimic.preprocess import preprocess

    bag = tmp_path / "s.bag"
    simulate_to_file(bag, n_demos=2, seed=5)
    out = tmp_path / "a" / "b" / "ds"
    res = preprocess([bag], out=out, figures=False)
    assert res.dataset is not None and (out / "dataset.json").is_file()

"""Report: figures and index.html from a hand-made results table with known best values."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mimic.errors import DatasetError
from mimic.evaluation.report import (
    FIGURES,
    best_runs,
    best_table,
    make_report,
    release_share,
    throw_metric,
)
from mimic.evaluation.sweep.results import varying_settings
from tests.helpers.evaluation import hand_table


def test_summaries_have_the_known_values():
    table = hand_table()
    ok = table[table.status == "ok"]
    best = best_table(ok).set_index(["model", "split"])
    assert best.loc[("mlp", "val"), "throw_error"] == pytest.approx(1 / 6)
    assert best.loc[("gru", "val"), "throw_error"] == pytest.approx(1 / 8)
    assert best.loc[("gru", "train"), "cosine"] == pytest.approx(0.97)
    share = release_share(ok).set_index("model")
    assert share.loc["mlp", "val_share_always_release"] == pytest.approx(5 / 6)
    assert share.loc["gru", "train_share_always_release"] == pytest.approx(0.5)
    assert share.loc["gru", "share_always_release_both"] == pytest.approx(0.5)
    tops = best_runs(ok, metric="throw_error").set_index("model")
    assert tops.loc["mlp", "run_id"] == "r5" and tops.loc["gru", "run_id"] == "r7"
    tops = best_runs(ok).set_index("model")  # target_miss by default
    assert tops.loc["mlp", "run_id"] == "r1" and tops.loc["gru", "run_id"] == "r6"
    assert "val_target_miss" in tops and "val_throw_error" in tops
    assert best.loc[("mlp", "val"), "target_miss"] == pytest.approx(0.1)
    assert varying_settings(ok)[:3] == ["hidden", "epochs", "lr"]


def test_report_from_a_table_file(tmp_path):
    path = tmp_path / "results.parquet"
    hand_table().to_parquet(path, index=False)
    index = make_report(path)
    assert index == tmp_path / "report" / "index.html"
    html = index.read_text()
    for name in FIGURES:
        png = tmp_path / "report" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
        assert name in html
    assert "1 failed" in html and "r5" in html and "inf" in html
    assert pd.read_csv(tmp_path / "report" / "release_share.csv").shape[0] == 2


def test_report_needs_finished_runs(tmp_path):
    with pytest.raises(DatasetError, match="no results"):
        make_report(tmp_path)
    t = hand_table()
    t["status"] = "failed"
    t.to_csv(tmp_path / "results.csv", index=False)
    with pytest.raises(DatasetError, match="no finished run"):
        make_report(tmp_path)


def test_metric_falls_back_to_the_paper_for_old_tables():
    ok = hand_table()
    ok = ok[ok.status == "ok"].drop(columns=["train_target_miss", "val_target_miss"])
    assert throw_metric(ok) == "throw_error"
    assert best_runs(ok).set_index("model").loc["mlp", "run_id"] == "r5"
    ok["val_target_miss"] = np.nan  # evaluated before the key existed: all NaN
    assert throw_metric(ok) == "throw_error"
    with pytest.raises(DatasetError, match="unknown report metric"):
        throw_metric(ok, "cosine")


def test_report_ranks_by_the_chosen_metric(tmp_path):
    path = tmp_path / "results.csv"
    hand_table().to_csv(path, index=False)
    make_report(path, tmp_path / "a")
    assert (
        pd.read_csv(tmp_path / "a" / "best_runs.csv").set_index("model").loc["mlp", "run_id"]
        == "r1"
    )
    html = (tmp_path / "a" / "index.html").read_text()
    assert "lowest val target miss" in html and "target_miss_demo" in html
    make_report(path, tmp_path / "b", metric="throw_error")
    assert (
        pd.read_csv(tmp_path / "b" / "best_runs.csv").set_index("model").loc["mlp", "run_id"]
        == "r5"
    )

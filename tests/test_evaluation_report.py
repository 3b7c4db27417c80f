"""Report: figures and index.html from a hand-made results table with known best values."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from mimic.errors import DatasetError
from mimic.evaluation.evaluate import METRIC_KEYS
from mimic.evaluation.report import (
    FIGURES,
    best_runs,
    best_table,
    make_report,
    release_share,
    throw_metric,
)
from mimic.evaluation.sweep.results import varying_settings


def hand_table() -> pd.DataFrame:
    rows = []
    for i, (model, hidden, epochs) in enumerate(
        itertools.chain(
            itertools.product(["mlp"], [128, 256, 512], [20, 50]),
            itertools.product(["gru"], [128, 256], [300]),
        )
    ):
        row = {
            "run_id": f"r{i}",
            "group": model,
            "dataset": "compact",
            "dataset_id": "abc",
            "status": "ok",
            "error": "",
            "model": model,
            "hidden": hidden,
            "epochs": epochs,
            "lr": 1e-4 if model == "mlp" else 1e-3,
            "time_signal": True,
            "train_seconds": 1.0 + i,
        }
        for split in ("train", "val"):
            for key in METRIC_KEYS:
                row[f"{split}_{key}"] = 0.5
            row[f"{split}_cosine"] = 0.9 + 0.01 * i
            row[f"{split}_throw_error"] = 1.0 / (1 + i)
            # target miss ranks differently: best MLP r1, best GRU r6
            row[f"{split}_target_miss"] = 0.1 + 0.05 * abs(i - (1 if model == "mlp" else 6))
            row[f"{split}_release_rate"] = 1.0
        rows.append(row)
    df = pd.DataFrame(rows)
    # the best MLP by throw error is r5 (512, 50 epochs); make r4 never release on val
    df.loc[df.run_id == "r4", "val_throw_error"] = np.inf
    df.loc[df.run_id == "r4", "val_release_rate"] = 0.8
    df.loc[df.run_id == "r7", "train_release_rate"] = 0.9  # one of the two GRUs
    failed = {c: np.nan for c in df.columns}
    failed.update(run_id="bad", status="failed", error="boom", model="gru", hidden=512)
    return pd.concat([df, pd.DataFrame([failed])], ignore_index=True)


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

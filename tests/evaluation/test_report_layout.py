"""The report pages' layout (issue 23 item 6): one named frame per table, tables split to fit the
page with their key columns repeated, figures small enough to be shown at their own size, the
note of a validation loss that rose; and, in headless Chromium, no table wider than the page."""

from __future__ import annotations

import csv
import json
import os
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.end_to_end.browser import find_chromium, measure_layout
from mimic.end_to_end.html_report import ReportSection, write_report
from mimic.evaluation.report import make_report
from mimic.evaluation.report_tables import PAGE_CHARS
from mimic.evaluation.report_training import run_loss_notes
from tests.helpers.evaluation import hand_table


class _Frames(HTMLParser):
    """The table frames of a page: name, then each part's header and row texts."""

    def __init__(self) -> None:
        super().__init__()
        self.frames: list[dict] = []
        self._cell: list[str] | None = None
        self._row: list[str] | None = None
        self._in_caption = False

    def handle_starttag(self, tag: str, attrs: list) -> None:
        a = dict(attrs)
        if tag == "figure" and "table-frame" in (a.get("class") or ""):
            self.frames.append({"name": a.get("data-name"), "caption": "", "parts": []})
        elif tag == "figcaption" and self.frames:
            self._in_caption = True
        elif tag == "table" and self.frames:
            self.frames[-1]["parts"].append([])
        elif tag == "tr" and self.frames:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag == "figcaption":
            self._in_caption = False
        elif tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append("".join(self._cell))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.frames[-1]["parts"][-1].append(self._row)
            self._row = None

    def handle_data(self, data: str) -> None:
        if self._in_caption:
            self.frames[-1]["caption"] += data
        if self._cell is not None:
            self._cell.append(data)


def frames_of(page: Path) -> list[dict]:
    parser = _Frames()
    parser.feed(page.read_text())
    return parser.frames


def _wide_frame() -> pd.DataFrame:
    """Two key columns and 24 metric columns with long names: far wider than a page."""
    rng = np.random.default_rng(0)
    data = {"model": ["mlp", "gru", "lstm"], "split": ["val", "val", "train"]}
    for i in range(24):
        data[f"metric_number_{i:02d}_robust"] = rng.random(3) * 10 ** (i % 5)
    return pd.DataFrame(data)


def test_a_wide_table_is_split_into_parts_that_fit_the_page(tmp_path) -> None:
    df = _wide_frame()
    page = write_report(
        tmp_path / "index.html", "T", [ReportSection("S", tables=[("Wide metrics", df)])]
    )
    (frame,) = frames_of(page)
    assert frame["name"] == frame["caption"] == "Wide metrics"
    parts = frame["parts"]
    assert len(parts) > 1
    seen: list[str] = []
    for part in parts:
        header, *rows = part
        assert header[:2] == ["model", "split"]  # the key columns in every part
        assert [r[:2] for r in rows] == [["mlp", "val"], ["gru", "val"], ["lstm", "train"]]
        seen += header[2:]
        # what one part holds, in characters: widest header word or cell, plus 3 of padding
        width = sum(
            max([*(len(w) for w in h.replace("_", " ").split()), *(len(r[i]) for r in rows)]) + 3
            for i, h in enumerate(header)
        )
        assert width <= PAGE_CHARS
    assert seen == [str(c) for c in df.columns[2:]]  # every column once, in order
    # every number is shown whole (4 significant digits)
    values = {f"{v:.4g}" for v in df.iloc[:, 2:].to_numpy().ravel()}
    cells = {c for part in parts for row in part[1:] for c in row[2:]}
    assert values == cells


def test_every_table_of_the_sweep_report_has_a_named_frame(tmp_path) -> None:
    table = hand_table()
    table.to_csv(tmp_path / "results.csv", index=False)
    index = make_report(tmp_path / "results.csv", tmp_path / "report")
    frames = frames_of(index)
    names = [f["name"] for f in frames]
    assert names[:2] == ["Best runs", "Release on every rollout"] and names[-1] == "All runs"
    assert index.read_text().count("<table") == sum(len(f["parts"]) for f in frames)
    # the figures are at most ~1100 px wide: a 1200 px page shows them at their own size
    import matplotlib.image as mpimg

    for png in sorted((tmp_path / "report").glob("*.png")):
        assert mpimg.imread(png).shape[1] <= 1150, png.name


def _tiny_run(session: Path, out: Path, lr: float) -> Path:
    from mimic.policies import TrainConfig, train

    cfg = TrainConfig(model="gru", hidden=8, epochs=4, lr=lr, seed=0, val_every=1)
    train(session, cfg, out)
    return out


def _rewrite_val_loss(run: Path, values: list[float]) -> None:
    """The run's loss.csv with these validation losses (a history like a long over-fitting run)."""
    with (run / "loss.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    for row, v in zip(rows, values, strict=True):
        row["val_loss"] = str(v)
    with (run / "loss.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_a_validation_loss_that_rose_gets_a_note(throw_session, tmp_path) -> None:
    run = _tiny_run(throw_session, tmp_path / "run", lr=1e-3)
    shipped = json.loads((run / "run.json").read_text())["training"]["best_epoch"]
    # the real run: its note (if any) names its own shipped epoch
    for note in run_loss_notes(run):
        assert f"epoch {shipped}" in note
    # the same run with a history that falls to epoch 2 and rises after it
    info = json.loads((run / "run.json").read_text())
    info["training"]["best_epoch"] = 2
    (run / "run.json").write_text(json.dumps(info))
    _rewrite_val_loss(run, [1.0, 0.5, 0.6, 0.8])
    (note,) = run_loss_notes(run)
    assert "rose after the shipped epoch 2, from 0.5 to 0.8 at epoch 4 (+60 %" in note
    # shipped by another selection at a loss above the lowest
    info["training"].update(best_epoch=4, selected_by="target_miss")
    (run / "run.json").write_text(json.dumps(info))
    (note,) = run_loss_notes(run)
    assert "ships epoch 4 (selected by target_miss)" in note and "0.5 at epoch 2" in note
    # a flat history: nothing to say
    _rewrite_val_loss(run, [1.0, 0.5, 0.5, 0.5])
    assert run_loss_notes(run) == []


def test_the_sweep_report_notes_a_best_run_whose_loss_rose(throw_session, tmp_path) -> None:
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    hand_table().to_csv(sweep / "results.csv", index=False)
    # r6 is the best GRU by target miss (hand_table): its run folder with a rising history
    run = _tiny_run(throw_session, sweep / "runs" / "r6" / "policy", lr=1e-3)
    info = json.loads((run / "run.json").read_text())
    info["training"]["best_epoch"] = 2
    (run / "run.json").write_text(json.dumps(info))
    _rewrite_val_loss(run, [1.0, 0.5, 0.6, 0.8])
    text = make_report(sweep).read_text()
    assert "run r6: the validation loss rose after the shipped epoch 2" in text
    # the terminal says it too
    res = CliRunner().invoke(app, ["report", str(sweep), "--out", str(tmp_path / "r1")])
    assert res.exit_code == 0, res.output
    assert "note: run r6: the validation loss rose after the shipped epoch 2" in " ".join(
        res.output.split()
    )
    # a table file alone (no run folders): no note, no error
    assert (
        "validation loss rose"
        not in make_report(sweep / "results.csv", tmp_path / "r2").read_text()
    )


def _need_chromium() -> None:
    if find_chromium() is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI (.ci/run installs Debian's chromium)")
        pytest.skip("chromium is not installed (apt-get install chromium)")


@pytest.mark.browser
@pytest.mark.parametrize("width", [1280, 1024])
def test_no_table_of_the_pages_overflows_in_chromium(tmp_path, width) -> None:
    _need_chromium()
    table = hand_table()
    table.to_csv(tmp_path / "results.csv", index=False)
    sweep = make_report(tmp_path / "results.csv", tmp_path / "report")
    demo = write_report(
        tmp_path / "demo.html",
        "T",
        [
            ReportSection("Wide", tables=[("Wide metrics", _wide_frame())]),
            ReportSection("Runs", tables=[("All runs", table)]),
        ],
    )
    for page in (sweep, demo):
        layout = measure_layout(page, width=width)
        assert len(layout.tables) >= 3
        assert layout.overflowing_tables() == [], f"{page.name} at {width} px"
        if width == 1280:
            assert layout.shrunk_images() == [], page.name

"""End to end: `mimic demo --quick` into a temp folder, then the page in headless Chromium."""

from __future__ import annotations

import html
import json
import os
import re

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.end_to_end.browser import find_chromium, measure_layout, render_page
from mimic.end_to_end.html_report import ReportSection, Trajectory3D, write_report
from mimic.evaluation.report_training import run_loss_notes


def _errors(dom: str) -> int:
    m = re.search(r'id="js-errors"[^>]*data-count="(\d+)"', dom)
    assert m, "error box missing from the page"
    return int(m.group(1))


def test_report_page_is_self_contained(tmp_path) -> None:
    t = np.linspace(0, 1, 30)
    tr = Trajectory3D(
        "a",
        np.c_[t, t**2, 1 + 0 * t],
        release_index=10,
        target=np.array([2.0, 0, 0]),
        landing=np.array([1.9, 0.1, 0]),
    )
    page = write_report(
        tmp_path / "index.html",
        "T",
        [ReportSection("S", "x", [("tab", pd.DataFrame({"a": [1.5]}))])],
        [tr],
    )
    text = page.read_text()
    assert "<table" in text and "plotly" in text.lower()
    assert 'src="http' not in text and "src='http" not in text  # nothing fetched from the web


@pytest.mark.slow
def test_demo_quick_renders_in_chromium(tmp_path, monkeypatch) -> None:
    out = tmp_path / "demo"
    monkeypatch.setenv("COLUMNS", "80")  # as `make demo` prints: through make, not a TTY
    res = CliRunner().invoke(app, ["demo", "--quick", "--out", str(out)], terminal_width=80)
    assert res.exit_code == 0, res.output
    assert "…" not in res.output  # no table cuts a number or a header at 80 columns
    index = out / "index.html"
    assert index.is_file()
    for name in ("compact", "wide"):
        assert (out / "datasets" / name / "dataset.json").is_file()
    assert (out / "runs").is_dir() and len(list((out / "runs").glob("*/run.json"))) == 2
    assert len(list((out / "throws").glob("plan-*.csv"))) == 3
    # every new target is thrown (--method throw) and lands on it; the report names the frame
    results = [json.loads(p.read_text()) for p in sorted((out / "throws").glob("result-?.json"))]
    assert len(results) == 3 and all(r["miss_distance"] < 0.02 for r in results)
    assert "robot base frame" in index.read_text() and "bottle flight" in index.read_text()
    # a validation loss that rose after the shipped epoch is said in the Training section
    notes = [n for run in sorted((out / "runs").iterdir()) for n in run_loss_notes(run)]
    for note in notes:
        assert html.escape(note) in index.read_text()
    # and every inf throw metric (null in metrics.json) has its reason below the Metrics table
    for path in sorted((out / "runs").glob("*/metrics-*.json")):
        for key, value in json.loads(path.read_text()).items():
            if value is None and key in ("throw_error", "throw_error_robust", "target_miss"):
                assert f"{key} is inf" in index.read_text(), (path, key)
    if find_chromium() is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI (.ci/run installs Debian's chromium)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    page = render_page(index, tmp_path / "screenshot.png")
    assert _errors(page.dom) == 0, "JavaScript errors on the page"
    assert page.dom.count("<table") >= 4
    assert 'id="view3d"' in page.dom and 'data-rendered="1"' in page.dom
    assert "gl-container" in page.dom  # plotly's WebGL scene was built
    assert page.screenshot is not None and page.screenshot.stat().st_size > 10_000
    layout = measure_layout(index, width=1280)
    assert layout.overflowing_tables() == [] and layout.shrunk_images() == []
    assert len(layout.tables) >= 5

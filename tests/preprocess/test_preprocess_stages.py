"""The named steps of pre-processing (``mimic.preprocess.stages``, ``demo_events``,
``demo_targets``), each run on its own on recordings ``mimic simulate`` writes to real files:
what each step returns, and that run in order they give what ``analyse_recording`` gives."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.preprocess import SessionConfig
from mimic.preprocess.bodies import read_bodies
from mimic.preprocess.demo_events import find_demos
from mimic.preprocess.demo_targets import fit_flights
from mimic.preprocess.pipeline import analyse_recording
from mimic.preprocess.resample import resample_bodies
from mimic.preprocess.stages import assemble_demos, on_capture_clock, split_recording


def _simulate(tmp_path, family: str, n: int, seed: int):
    """A session of ``family`` written by ``mimic simulate``, its tracks and its truth."""
    out = tmp_path / f"{family}.bag"
    args = ["simulate", str(out), "--family", family, "-n", str(n), "--seed", str(seed)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    truth = json.loads(out.with_name(out.name + ".truth.json").read_text())
    return str(out), read_bodies(str(out), SessionConfig()), truth


def _steps(tracks, config: SessionConfig, source: str):
    """Every step of ``analyse_recording``, in its order."""
    clocked = on_capture_clock(tracks, config, source)
    rs = config.resample
    grid = resample_bodies(clocked.tracks, rs.rate_hz, rs.method, rs.max_gap_s)
    rec, split = split_recording(grid, config, source, clocked.timing_noise)
    demos = find_demos(rec, split)
    flights = fit_flights(rec, demos)
    flags = assemble_demos(rec, demos)
    return clocked, rec, split, demos, flights, flags


def test_a_session_at_a_datum_is_split_at_the_datum_the_truth_has(tmp_path) -> None:
    source, tracks, truth = _simulate(tmp_path, "default", 5, 21)
    config = SessionConfig()
    clocked, rec, split, demos, flights, flags = _steps(tracks, config, source)
    assert clocked.clock.kind == "exposure" and clocked.timing_noise == 0.0
    assert split.mode == "datum" and split.datum is not None
    assert np.linalg.norm(np.subtract(split.datum, truth["datum_xy"])) < 0.05
    assert split.axis == truth["throw_axis"] and rec.ev.throw_axis == truth["throw_axis"]
    assert config.events.throw_axis == "auto"  # the caller's config is not changed
    assert len(demos) == truth["n_demos"]
    kept = [d for d in demos if d.info.ok]
    assert kept and all(d.features is not None for d in kept)
    assert flights.drag_k == pytest.approx(0.168, rel=0.1)  # the simulated bottle's k

    # run in order, the steps are analyse_recording
    whole = analyse_recording(read_bodies(source, config), config, source)
    assert [d.info.id for d in whole.demos] == [d.info.id for d in demos]
    assert [d.info.target for d in whole.demos] == [d.info.target for d in demos]
    assert whole.warnings == clocked.warnings + flights.warnings + flags
    assert whole.drag_k == flights.drag_k and whole.datum_xy == split.datum


def test_a_forward_filled_windowed_session_keeps_its_grid_stamps_and_its_windows(
    tmp_path,
) -> None:
    source, tracks, truth = _simulate(tmp_path, "paper", 4, 22)
    clocked, rec, split, demos, flights, _ = _steps(tracks, SessionConfig(), source)
    assert clocked.clock.kind == "filled"
    step = 1.0 / clocked.clock.rate_hz
    assert clocked.timing_noise == pytest.approx(step / np.sqrt(12.0))
    assert any("repeats dropped" in w for w in clocked.warnings)
    assert split.mode == "windows" and split.datum is None
    assert len(split.segments) == len(demos) == truth["n_demos"]
    assert rec.timing_noise == clocked.timing_noise
    assert flights.drag_k is not None and flights.drag_spread >= 0.0
    assert any(d.info.ok for d in demos)

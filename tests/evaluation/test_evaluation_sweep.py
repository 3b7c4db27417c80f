"""Sweeps: spec parsing and expansion, dry run, both backends, resume after failure/interruption."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.errors import ConfigError, MimicError
from mimic.evaluation.evaluate import METRIC_KEYS
from mimic.evaluation.spec import expand, load_spec
from mimic.evaluation.sweep import load_table, plan_sweep, run_sweep
from mimic.evaluation.sweep.backends import plan_resources
from mimic.evaluation.sweep.records import RunFailure, RunResult
from tests.conftest import REPO
from tests.helpers.evaluation import tiny_dataset

SPEC = """
name = "tiny"

[datasets.tiny]
path = "ds"

[[groups]]
name = "mlp"
settings = {{ model = "mlp", epochs = 2, val_every = 1 }}
grid = {{ hidden = [8, 16] }}

[[groups]]
name = "gru"
settings = {{ model = "gru", epochs = 2, hidden = 8 }}
runs = [ {{ lr = 1e-3 }} {extra} ]
"""


def write_spec(folder: Path, extra: str = "") -> Path:
    spec = folder / "spec.toml"
    spec.write_text(SPEC.format(extra=extra))
    return spec


@pytest.fixture()
def sweep_folder(tmp_path):
    tiny_dataset(tmp_path / "ds")
    return tmp_path


# ---------------------------------------------------------------- spec + dry run


def test_expansion_counts_settings_and_stable_ids(tmp_path):
    spec_path = tmp_path / "s.toml"
    spec_path.write_text(
        """
[datasets.a]
path = "a"
[datasets.b]
simulate = { demos = 10, seed = 3, style = "wide" }
[[groups]]
settings = { model = "mlp" }
grid = { hidden = [128, 256], epochs = [20, 50, 100], time_signal = [true, false] }
[[groups]]
datasets = ["b"]
settings = { model = "gru" }
grid = { hidden = [128] }
runs = [ { lr = 1e-3 }, { lr = 1e-4 } ]
"""
    )
    spec = load_spec(spec_path)
    runs = expand(spec, spec_path)
    assert len(runs) == 2 * 12 + 2
    assert {r.dataset for r in runs[:24]} == {"a", "b"}
    assert runs[-1].settings["lr"] == 1e-4 and runs[-1].settings["model"] == "gru"
    assert "seed" in runs[0].settings  # defaults of TrainConfig are filled in
    assert len({r.run_id for r in runs}) == len(runs)
    assert [r.run_id for r in expand(load_spec(spec_path), spec_path)] == [r.run_id for r in runs]


@pytest.mark.parametrize(
    "body, match",
    [
        ('[datasets.a]\npath="a"\n[[groups]]\nsettings={hiden=3}\n', "hiden"),
        ('[datasets.a]\npath="a"\n[[groups]]\ndatasets=["z"]\n', "'z'"),
        ("[datasets.a]\n[[groups]]\n", "path"),
        ('[datasets.a]\npath="a"\ntypo=1\n[[groups]]\n', "typo"),
        ('[datasets.a]\npath="a"\n[[groups]]\ngrid={hidden=[]}\n', "empty"),
    ],
)
def test_bad_specs_name_the_problem(tmp_path, body, match):
    p = tmp_path / "bad.toml"
    p.write_text(body)
    with pytest.raises(ConfigError, match=match):
        plan_sweep(p, tmp_path / "out")


def test_paper_and_small_specs_expand():
    paper = plan_sweep(REPO / "sweeps" / "paper.toml", "unused")
    models = [r.settings["model"] for r in paper.runs]
    assert models.count("mlp") == 48 and models.count("gru") == 36
    assert {r.dataset for r in paper.runs} == {"compact", "wide"}
    small = plan_sweep(REPO / "sweeps" / "small.toml", "unused")
    assert 2 <= len(small.runs) <= 8
    # the paper is reproduced without pose input noise; the second spec is the same grid with
    # today's default (TrainConfig.input_noise = 0.02)
    from mimic.policies import TrainConfig

    assert all(r.settings["input_noise"] == 0.0 for r in paper.runs)
    today = plan_sweep(REPO / "sweeps" / "paper-defaults.toml", "unused")
    assert [r.run_id for r in today.runs] != [] and len(today.runs) == len(paper.runs)
    assert all(r.settings["input_noise"] == 0.02 for r in today.runs)
    assert TrainConfig().input_noise == 0.02


def test_dry_run_prints_the_runs_and_trains_nothing(sweep_folder):
    spec = write_spec(sweep_folder)
    res = CliRunner().invoke(
        app, ["sweep", str(spec), "--out", str(sweep_folder / "o"), "--dry-run"]
    )
    assert res.exit_code == 0, res.output
    assert "3 runs (3 to run, 0 complete) in 3 training tasks" in " ".join(res.output.split())
    assert not (sweep_folder / "o").exists()


def test_resources_never_oversubscribe():
    cores = os.cpu_count() or 1
    for workers in (None, 1, 2, 3, 8):
        w, t = plan_resources(workers)
        assert w * t <= max(cores, w)


# ---------------------------------------------------------------- running sweeps


def check_table(table: pd.DataFrame, n: int) -> None:
    assert len(table) == n
    assert (table["status"] == "ok").all()
    for col in ("model", "hidden", "epochs", "lr", "time_signal", "train_seconds", "dataset"):
        assert col in table.columns
    for split in ("train", "val"):
        for key in METRIC_KEYS:
            assert f"{split}_{key}" in table.columns
    assert table["train_seconds"].gt(0).all()
    assert table["val_release_rate"].between(0, 1).all()
    assert sorted(table["hidden"]) == [8, 8, 16]
    # defaults the spec left open are recorded as training resolved them (run.json)
    by_model = table.groupby("model")
    assert set(by_model["lr"].first()) == {1e-3, 1e-4}
    assert by_model["batch_size"].first().to_dict() == {"gru": 32, "mlp": 64}


def test_local_pool_sweep_then_resume_after_failure(sweep_folder):
    torch_threads_before = __import__("torch").get_num_threads()
    spec = write_spec(sweep_folder, extra=', { lr = 1e-3, model = "no-such-model" }')
    out = sweep_folder / "out"
    first = run_sweep(spec, out, workers=2, progress=False)
    assert (first.n_runs, first.n_trained, first.n_failed) == (4, 3, 1)
    assert "no-such-model" in first.failures[0]["error"]
    table = load_table(out)
    assert set(table["status"]) == {"ok", "failed"}
    check_table(table[table["status"] == "ok"], 3)
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(table.columns)
    np.testing.assert_allclose(csv["val_cosine"], table["val_cosine"])
    # every run wrote its own metrics, and the table carries them unchanged
    ok = table[table["status"] == "ok"].iloc[0]
    run_dir = out / "runs" / ok["run_id"]
    metrics = json.loads((run_dir / "metrics_val.json").read_text())
    assert list(metrics) == list(METRIC_KEYS)
    assert metrics["cosine"] == pytest.approx(ok["val_cosine"])
    assert (run_dir / "policy" / "weights.safetensors").is_file()
    result = json.loads((run_dir / "result.json").read_text())
    assert set(result) == RunResult.__required_keys__  # the typed record is the file
    failed = next(out.glob("runs/*/error.json"))
    keys = set(json.loads(failed.read_text()))
    assert RunFailure.__required_keys__ <= keys <= RunFailure.__required_keys__ | {"wall_seconds"}
    assert 2 * result["threads"] <= max(os.cpu_count() or 1, 2)  # workers x threads <= cores
    assert result["cpu_seconds"] > 0 and result["settings"]["hidden"] == ok["hidden"]

    # interruption: one run lost its result.json (crash before the last write)
    results = sorted(out.glob("runs/*/result.json"))
    stamps = {p: p.stat().st_mtime_ns for p in results}
    lost = results[0]
    lost.unlink()
    second = run_sweep(spec, out, workers=1, progress=False)
    assert (second.n_skipped, second.n_trained, second.n_failed) == (2, 1, 1)
    for p in results[1:]:
        assert p.stat().st_mtime_ns == stamps[p]  # complete runs were not retrained
    assert lost.is_file()
    check_table(load_table(out).query("status == 'ok'"), 3)
    assert __import__("torch").get_num_threads() >= 1
    __import__("torch").set_num_threads(torch_threads_before)


def test_cli_sweep_and_report(sweep_folder):
    spec = write_spec(sweep_folder)
    out = sweep_folder / "out"
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "3 trained" in res.output
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "1"])
    assert "0 trained, 3 already complete" in res.output
    res = runner.invoke(app, ["report", str(out)])
    assert res.exit_code == 0, res.output
    html = (out / "report" / "index.html").read_text()
    for fig in ("fig6_best_per_metric.png", "fig7_best_throw_per_value.png", "fig8_width.png"):
        assert (out / "report" / fig).stat().st_size > 1000
        assert fig in html
    # evaluate a trained run on its own through the CLI
    run_dir = next(out.glob("runs/*gru*")) / "policy"
    metrics = sweep_folder / "m" / "metrics.json"
    res = runner.invoke(
        app,
        ["evaluate", str(run_dir), "--dataset", str(sweep_folder / "ds"), "--out", str(metrics)],
    )
    assert res.exit_code == 0, res.output
    assert "throw_error" in res.output
    assert list(json.loads(metrics.read_text())) == list(METRIC_KEYS)
    assert len(pd.read_csv(sweep_folder / "m" / "metrics_per_demo.csv")) == 2


@pytest.mark.slow  # starting a local Ray instance takes ~20-40 s on 2 busy cores
def test_ray_backend(sweep_folder):
    pytest.importorskip("ray")
    spec = write_spec(sweep_folder)
    out = sweep_folder / "out"
    summary = run_sweep(spec, out, backend="ray", workers=2, threads=1, progress=False)
    assert (summary.n_trained, summary.n_failed) == (3, 0), summary.failures
    check_table(load_table(out), 3)


@pytest.mark.slow
def test_killed_sweep_resumes(sweep_folder):
    """Kill a real `mimic sweep` process after its first result; the rerun trains only the rest."""
    spec = write_spec(sweep_folder)
    out = sweep_folder / "out"
    cmd = [
        sys.executable,
        "-m",
        "mimic.cli",
        "sweep",
        str(spec),
        "--out",
        str(out),
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob("runs/*/result.json")) and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        proc.kill()
        proc.wait()
    first = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/result.json")}
    assert 1 <= len(first) < 3
    summary = run_sweep(spec, out, workers=1, progress=False)
    assert summary.n_skipped == len(first) and summary.n_trained == 3 - len(first)
    assert all(p.stat().st_mtime_ns == t for p, t in first.items())


def test_missing_dataset_fails_only_its_runs(sweep_folder):
    spec = sweep_folder / "two.toml"
    spec.write_text(
        '[datasets.good]\npath = "ds"\n[datasets.gone]\npath = "nowhere"\n'
        '[[groups]]\nsettings = { model = "mlp", hidden = 8, epochs = 1 }\n'
    )
    summary = run_sweep(spec, sweep_folder / "out", workers=1, progress=False)
    assert (summary.n_trained, summary.n_failed) == (1, 1)
    assert summary.failures[0]["dataset"] == "gone"
    assert "not found" in summary.failures[0]["error"]
    table = load_table(sweep_folder / "out")
    assert dict(zip(table["dataset"], table["status"], strict=True)) == {
        "good": "ok",
        "gone": "failed",
    }


def test_backend_errors_are_clear(sweep_folder, monkeypatch):
    spec = write_spec(sweep_folder)
    with pytest.raises(ConfigError, match="backend"):
        run_sweep(spec, sweep_folder / "out", backend="slurm", progress=False)
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(MimicError, match="pip install"):
        run_sweep(spec, sweep_folder / "out", backend="ray", progress=False)
    assert not list((sweep_folder / "out").glob("runs/*/result.json"))


def test_ctrl_c_drops_the_queue_and_still_writes_the_table(sweep_folder, monkeypatch):
    """SIGINT in the main process: the finished runs are tabled, the queued ones dropped, and
    the same command resumes (they were the issue's 'waits for every queued run, no table')."""
    from mimic.errors import MimicError
    from mimic.evaluation.sweep import backends
    from mimic.evaluation.sweep.execute import execute_task

    real = execute_task

    def first_then_ctrl_c(tasks, workers, threads, address, done):
        done(real(tasks[0]))
        raise KeyboardInterrupt

    monkeypatch.setitem(backends.BACKENDS, "local", first_then_ctrl_c)
    spec, out = write_spec(sweep_folder), sweep_folder / "out"
    with pytest.raises(MimicError, match=r"interrupted with 1 of 3 runs complete"):
        run_sweep(spec, out, workers=1, progress=False)
    assert len(load_table(out)) == 1  # the finished run is in the table
    monkeypatch.undo()
    again = run_sweep(spec, out, workers=1, progress=False)
    assert again.n_trained == 2 and again.n_failed == 0


def test_a_sweep_with_robot_true_carries_the_robot_chain(tmp_path, throw_session):
    """spec ``robot = true``: every run is also planned and thrown in MuJoCo (evaluate --robot);
    its planned share and miss join the results table and the report's best runs."""
    spec = tmp_path / "robot.toml"
    spec.write_text(
        f'name = "robot"\nsplits = ["val"]\nrobot = true\n\n'
        f'[datasets.s]\npath = "{throw_session}"\n\n'
        '[[groups]]\nname = "gru"\nsettings = { model = "gru", epochs = 3, hidden = 16 }\n'
    )
    out = tmp_path / "out"
    res = run_sweep(spec, out, workers=1, progress=False)
    assert (res.n_trained, res.n_failed) == (1, 0)
    table = load_table(out)
    for key in ("planned_share", "landed_share", "miss_median", "miss_worst"):
        assert f"val_robot_{key}" in table.columns
    share = float(table["val_robot_planned_share"].iloc[0])
    assert 0.0 <= share <= 1.0
    result = json.loads(next(out.glob("runs/*/result.json")).read_text())
    assert result["robot"]["val"]["planned_share"] == pytest.approx(share)
    metrics = json.loads(next(out.glob("runs/*/metrics_val.json")).read_text())
    assert metrics["robot"]["planned_share"] == pytest.approx(share)
    from mimic.evaluation.report import best_runs

    assert "val_robot_miss_median" in best_runs(table, "val").columns


def test_seeds_run_each_setting_several_times_and_give_mean_and_sd(sweep_folder):
    """``seeds = 3``: every setting runs with seeds s, s+1, s+2; results_by_setting.csv and the
    report give the mean and sd over them, which are those of the seeds' own rows."""
    spec = sweep_folder / "spec.toml"
    spec.write_text(
        'name = "seeds"\nseeds = 3\n[datasets.tiny]\npath = "ds"\n'
        '[[groups]]\nname = "mlp"\nsettings = { model = "mlp", epochs = 2, seed = 5 }\n'
        "grid = { hidden = [8, 16] }\n"
        '[[groups]]\nname = "one"\nseeds = 1\n'
        'settings = { model = "mlp", epochs = 1, hidden = 4 }\n'
    )
    plan = plan_sweep(spec, sweep_folder / "out")
    seeds = sorted((r.settings["hidden"], r.settings["seed"]) for r in plan.runs)
    assert seeds == [(4, 0), (8, 5), (8, 6), (8, 7), (16, 5), (16, 6), (16, 7)]
    run_sweep(spec, sweep_folder / "out", workers=1, progress=False)
    table = load_table(sweep_folder / "out")
    assert table.groupby("hidden")["setting_id"].nunique().to_dict() == {4: 1, 8: 1, 16: 1}
    by = pd.read_csv(sweep_folder / "out" / "results_by_setting.csv")
    assert sorted(by["seeds"]) == [1, 3, 3]
    for hidden in (8, 16):
        row = by[by["hidden"] == hidden].iloc[0]
        vals = table[table["hidden"] == hidden]["val_cosine"]  # cosine: always finite
        rates = table[table["hidden"] == hidden]["val_release_rate"].to_numpy()
        assert row["release_rate_mean"] == pytest.approx(rates.mean())
        assert row["release_rate_sd"] == pytest.approx(np.std(rates, ddof=1), nan_ok=True)
        assert row["seed_values"] == "5 6 7" and len(vals) == 3
        assert row["release_rate_median"] == pytest.approx(np.median(rates))
        assert row["release_rate_best"] == pytest.approx(rates.max())
        misses = table[table["hidden"] == hidden]["val_target_miss"].to_numpy()
        assert row["target_miss_best"] == pytest.approx(misses.min())  # inf ranks last
    assert np.isnan(by[by["hidden"] == 4].iloc[0]["release_rate_sd"])  # one seed: no sd
    from mimic.evaluation.report import make_report

    html = make_report(sweep_folder / "out").read_text()
    assert "Mean ± sd over seeds per setting" in html and " ± " in html
    assert (sweep_folder / "out" / "report" / "seeds.csv").is_file()
    # the terminal: mimic report prints the same mean ± sd per setting, within 80 columns
    res = CliRunner().invoke(
        app,
        ["report", str(sweep_folder / "out"), "--out", str(sweep_folder / "rep")],
        env={"COLUMNS": "80"},
    )
    assert res.exit_code == 0, res.output
    assert "Mean ± sd over seeds per setting" in res.output
    assert max(len(line) for line in res.output.splitlines()) <= 80
    row = by[by["hidden"] == 16].iloc[0]
    want = f"{row['release_rate_mean']:.4g}"
    if np.isfinite(row["release_rate_sd"]):
        want += f" ± {row['release_rate_sd']:.2g}"
    assert want in res.output, res.output
    assert re.search(r"\b[0-3]/3\b", res.output)  # seeds releasing on every rollout
    assert "setting 2: mlp, hidden 16" in res.output  # each numbered setting spelt out below

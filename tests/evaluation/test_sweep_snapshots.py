"""Sweeps with epoch-prefix sharing: runs that differ only in epochs train once, with snapshots."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file
from typer.testing import CliRunner

from mimic.cli import app
from mimic.evaluation import evaluate, write_result
from mimic.evaluation.sweep import load_table, plan_sweep, run_sweep
from mimic.evaluation.sweep.execute import task_failure
from mimic.evaluation.sweep.schedule import make_tasks, training_groups
from mimic.policies import TrainConfig, load, train
from tests.conftest import REPO
from tests.helpers.evaluation import tiny_dataset

#: Two MLP widths x epochs 1, 2, 4 (two tasks of three runs) and one GRU on its own.
SPEC = """
name = "prefix"

[datasets.tiny]
path = "ds"

[[groups]]
name = "mlp"
settings = { model = "mlp", lr = 3e-3, val_every = 1 }
grid = { hidden = [8, 12], epochs = [1, 2, 4] }

[[groups]]
name = "gru"
settings = { model = "gru", epochs = 2, hidden = 8, lr = 1e-3 }
"""


@pytest.fixture()
def spec(tmp_path):
    tiny_dataset(tmp_path / "ds")
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return path


def weights(run_dir: Path) -> dict[str, torch.Tensor]:
    return load_file(str(run_dir / "policy" / "weights.safetensors"))


def results(out: Path) -> dict[str, dict]:
    return {
        p.parent.name: json.loads(p.read_text()) for p in sorted(out.glob("runs/*/result.json"))
    }


def test_paper_regimen_forms_28_training_tasks():
    plan = plan_sweep(REPO / "sweeps" / "paper.toml", "unused")
    groups = training_groups(plan.runs)
    assert len(groups) == 28 and sum(len(g) for g in groups) == 84
    for g in groups:
        epochs = [r.settings["epochs"] for r in g]
        assert epochs in ([20, 50, 100], [300, 600, 1200])
        assert len({r.dataset for r in g}) == 1
        rest = [{k: v for k, v in r.settings.items() if k != "epochs"} for r in g]
        assert all(x == rest[0] for x in rest)
    # a task is named after (and costed by) its longest run
    tasks = make_tasks(plan, threads=1)
    assert {t["task_id"] for t in tasks} == {g[-1].run_id for g in groups}


def test_runs_that_differ_in_more_than_epochs_stay_apart(spec):
    plan = plan_sweep(spec, spec.parent / "out")
    groups = training_groups(plan.runs)
    assert sorted(len(g) for g in groups) == [1, 3, 3]
    assert {g[0].settings["hidden"] for g in groups if len(g) == 3} == {8, 12}


def test_grouped_sweep_equals_separate_training_and_resumes(spec, tmp_path):
    out = tmp_path / "out"
    first = run_sweep(spec, out, workers=1, progress=False)
    assert (first.n_runs, first.n_tasks, first.n_trained, first.n_failed) == (7, 3, 7, 0)
    res = results(out)
    table = load_table(out)
    assert len(table) == 7 and (table["status"] == "ok").all()
    plan = plan_sweep(spec, out)
    by_id = {r.run_id: r for r in plan.runs}
    longest = {g[-1].run_id for g in training_groups(plan.runs)}
    for rid, r in res.items():
        assert (r["snapshot_of"] is None) == (rid in longest)
        info = load(out / "runs" / rid / "policy").info
        assert info["hyperparameters"]["epochs"] == by_id[rid].settings["epochs"]
        assert r["settings"]["epochs"] == by_id[rid].settings["epochs"]

    # a snapshot run is the run trained on its own: same weights, same metrics
    snap_id = next(
        rid for rid, r in res.items() if r["snapshot_of"] and r["settings"]["epochs"] == 2
    )
    settings = by_id[snap_id].settings
    direct = train(tmp_path / "ds", TrainConfig(**settings), tmp_path / "direct", progress=False)
    a, b = weights(out / "runs" / snap_id), load_file(str(direct.run_dir / "weights.safetensors"))
    assert set(a) == set(b) and all(torch.equal(a[k], b[k]) for k in a)
    write_result(evaluate(load(direct.run_dir), tmp_path / "ds", "val"), tmp_path / "m.json")
    direct_val = json.loads((tmp_path / "m.json").read_text())
    assert json.loads((out / "runs" / snap_id / "metrics_val.json").read_text()) == direct_val
    assert res[snap_id]["metrics"]["val"] == direct_val
    assert 0 < res[snap_id]["train_seconds"] < res[res[snap_id]["snapshot_of"]]["train_seconds"]

    # resume 1: the longest run of a task lost its result -> only it is trained again
    top = res[snap_id]["snapshot_of"]
    siblings = [rid for rid, r in res.items() if r["snapshot_of"] == top]
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/result.json")}
    (out / "runs" / top / "result.json").unlink()
    dry = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--dry-run"])
    assert "7 runs (1 to run, 6 complete) in 1 training tasks" in " ".join(dry.output.split())
    second = run_sweep(spec, out, workers=1, progress=False)
    assert (second.n_tasks, second.n_trained, second.n_skipped) == (1, 1, 6)
    assert results(out)[top]["snapshot_of"] is None
    for p, t in stamps.items():
        if p.parent.name != top:
            assert p.stat().st_mtime_ns == t

    # resume 2: a shorter run lost its result while the longest is complete -> the task trains
    # only up to the longest incomplete run (here: the 1-epoch one), the others stay untouched
    one = next(rid for rid in siblings if res[rid]["settings"]["epochs"] == 1)
    two = next(rid for rid in siblings if res[rid]["settings"]["epochs"] == 2)
    weight_stamps = {
        rid: (out / "runs" / rid / "policy" / "weights.safetensors").stat().st_mtime_ns
        for rid in (top, two)
    }
    (out / "runs" / one / "result.json").unlink()
    third = run_sweep(spec, out, workers=1, progress=False)
    assert (third.n_tasks, third.n_trained, third.n_skipped) == (1, 1, 6)
    again = results(out)[one]
    assert again["snapshot_of"] is None  # trained as itself: nothing longer was pending
    assert again["metrics"] == res[one]["metrics"]  # and identical to the snapshot before
    assert load(out / "runs" / one / "policy").info["training"]["epochs"] == 1
    for rid, t in weight_stamps.items():
        assert (out / "runs" / rid / "policy" / "weights.safetensors").stat().st_mtime_ns == t


def test_local_pool_runs_grouped_tasks(spec, tmp_path):
    out = tmp_path / "out"
    summary = run_sweep(spec, out, workers=2, progress=False)
    assert (summary.n_tasks, summary.n_trained, summary.n_failed) == (3, 7, 0), summary.failures
    res = results(out)
    assert sum(r["snapshot_of"] is not None for r in res.values()) == 4
    # the per-run costs of a task add up to the task: shorter runs are charged what they used
    assert all(r["wall_seconds"] > 0 and r["cpu_seconds"] >= 0 for r in res.values())


def test_dry_run_counts_tasks_and_marks_snapshots(spec):
    res = CliRunner().invoke(
        app, ["sweep", str(spec), "--out", str(spec.parent / "o"), "--dry-run"]
    )
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "7 runs (7 to run, 0 complete) in 3 training tasks" in text
    assert text.count("(snapshot)") == 4 and text.count("+2 snapshots") == 2
    assert not (spec.parent / "o").exists()


def test_a_dead_worker_keeps_what_its_task_finished(spec, tmp_path):
    plan = plan_sweep(spec, tmp_path / "out")
    task = next(t for t in make_tasks(plan, threads=1) if len(t["runs"]) == 3)
    finished = Path(task["runs"][0]["run_dir"])
    finished.mkdir(parents=True)
    (finished / "result.json").write_text(json.dumps({"status": "ok", "run_id": "x"}))
    out = task_failure(task, RuntimeError("worker died"))
    assert [r["status"] for r in out] == ["ok", "failed", "failed"]
    assert (
        "worker died"
        in json.loads((Path(task["runs"][2]["run_dir"]) / "error.json").read_text())["error"]
    )


def test_failed_training_fails_every_run_of_its_task(spec, tmp_path):
    bad = spec.parent / "bad.toml"
    bad.write_text(SPEC.replace('model = "gru", epochs = 2', 'model = "gru", epochs = 0'))
    bad.write_text(
        bad.read_text() + '\n[[groups]]\nname = "broken"\nsettings = { model = "nope" }\n'
        "grid = { epochs = [1, 2] }\n"
    )
    summary = run_sweep(bad, tmp_path / "out", workers=1, progress=False)
    failed = {f["run_id"]: f["error"] for f in summary.failures}
    assert summary.n_trained == 6 and len(failed) == 3  # 2 "nope" runs + the 0-epoch GRU
    assert sum("nope" in e for e in failed.values()) == 2
    assert sum("epochs" in e for e in failed.values()) == 1


@pytest.mark.slow  # starting a local Ray instance takes ~20-40 s on 2 busy cores
def test_ray_backend_runs_grouped_tasks(spec, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "out"
    summary = run_sweep(spec, out, backend="ray", workers=2, threads=1, progress=False)
    assert (summary.n_tasks, summary.n_trained, summary.n_failed) == (3, 7, 0), summary.failures
    assert sum(r["snapshot_of"] is not None for r in results(out).values()) == 4

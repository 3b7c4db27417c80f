"""One training task of a sweep, trained and evaluated: the function every backend runs.

A task (``plan.make_tasks``) is a plain dict, so that it pickles for a process pool and Ray
alike; so are the results. ``execute_task`` never raises: a failure becomes the run's
error.json and a ``status = "failed"`` result, and the sweep goes on with the other runs.
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from mimic.evaluation.sweep.records import RunFailure, RunRecord, RunResult
from mimic.evaluation.sweep.schedule import ERROR, RESULT, read_result
from mimic.io_utils import write_json_atomic
from mimic.policies.records import RunInfo


def set_threads(threads: int) -> None:
    """Limit torch (and the BLAS/OpenMP pools) to ``threads`` threads in this process."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(threads)
    import torch

    torch.set_num_threads(threads)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:  # already set or parallel work already started in this process
        pass


def worker_info() -> dict[str, Any]:
    """Where this process runs: host name, process id and, inside a Ray worker, the Ray node id
    (several Ray nodes may share one host)."""
    info: dict[str, Any] = {"host": socket.gethostname(), "pid": os.getpid(), "ray_node": None}
    ray = sys.modules.get("ray")  # imported by the Ray worker itself; never imported here
    if ray is not None:
        try:
            if ray.is_initialized():
                info["ray_node"] = ray.get_runtime_context().get_node_id()
        except Exception:  # an old or partial Ray: where it ran is only informative
            pass
    return info


class _Clock:
    """Wall and CPU seconds since the previous call (what a task spent on each of its runs)."""

    def __init__(self) -> None:
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def lap(self) -> tuple[float, float]:
        wall, cpu = time.perf_counter(), time.process_time()
        out = (wall - self.wall, cpu - self.cpu)
        self.wall, self.cpu = wall, cpu
        return out


def execute_task(task: dict[str, Any]) -> list[RunRecord]:
    """Train and evaluate the runs of one training task (``plan.make_tasks``); never raises.

    Returns one result per run of ``task["runs"]``, in that order. Runs whose result.json exists
    are skipped (``skipped: True``). Of the others, the one with the most epochs is trained into
    its ``RUN/policy`` (leftovers of an interrupted attempt are removed first) with a snapshot
    into each shorter run's ``RUN/policy`` at its epoch count; each run is evaluated on every
    split as soon as its policy is written, and its result.json is written last (atomically). A
    failure goes to the run's error.json and is returned as ``status = "failed"``: a failed
    evaluation fails only its run, a failed training every run of the task not finished yet.
    """
    runs = list(task["runs"])
    results: dict[str, RunRecord] = {}
    pending = []
    for r in runs:
        done = read_result(r["run_dir"])
        if done is not None:
            done["skipped"] = True
            results[r["run_id"]] = done
        else:
            pending.append(r)
    if not pending:
        return [results[r["run_id"]] for r in runs]
    pending.sort(key=lambda r: r["settings"]["epochs"])
    main, shorter = pending[-1], {r["settings"]["epochs"]: r for r in pending[:-1]}
    clock = _Clock()
    try:
        set_threads(int(task.get("threads", 1)))
        from mimic.dataset import load_dataset
        from mimic.evaluation.scoring import scorer_for
        from mimic.policies import TrainConfig, TrainResult, train
        from mimic.policies.training import fold_arch

        for r in pending:
            run_dir = Path(r["run_dir"])
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / ERROR).unlink(missing_ok=True)
            if (run_dir / "policy").exists():
                shutil.rmtree(run_dir / "policy")
        dataset = load_dataset(main["dataset_path"])
        where = worker_info()

        def evaluate_snapshot(trained: TrainResult) -> None:
            run = shorter[trained.epochs]
            results[run["run_id"]] = _evaluate_run(
                run, trained, dataset, clock, main["run_id"], where
            )

        cfg = TrainConfig(**fold_arch(main["settings"]))
        trained = train(
            dataset,
            cfg,
            Path(main["run_dir"]) / "policy",
            progress=False,
            snapshots={e: Path(r["run_dir"]) / "policy" for e, r in shorter.items()},
            on_snapshot=evaluate_snapshot,
            scorer=scorer_for(cfg.select),
        )
        results[main["run_id"]] = _evaluate_run(main, trained, dataset, clock, None, where)
    except Exception as exc:  # the sweep goes on past a bad run and reports it
        wall = clock.lap()[0]
        for r in pending:
            if r["run_id"] not in results:
                results[r["run_id"]] = failure(r, exc, wall_seconds=wall)
    return [results[r["run_id"]] for r in runs]


#: The robot chain's figures a sweep's results table carries (``SPLIT_robot_KEY`` columns).
ROBOT_COLUMNS = ("planned_share", "landed_share", "miss_median", "miss_worst")


def robot_headline(summary: dict[str, Any]) -> dict[str, Any]:
    """The robot chain's summary (``mimic.evaluation.robot_chain.ROBOT_KEYS``) cut to the
    figures a results table compares (``ROBOT_COLUMNS``; NaN as None)."""
    out = {}
    for key in ROBOT_COLUMNS:
        v = summary.get(key)
        out[key] = None if v is None or not np.isfinite(float(v)) else float(v)
    return out


def _evaluate_run(
    run: dict[str, Any],
    trained: Any,
    dataset: Any,
    clock: _Clock,
    snapshot_of: str | None,
    where: dict[str, Any],
) -> RunRecord:
    """Evaluate a trained run on every split; write its metrics and result.json (or error.json)."""
    try:
        from mimic.evaluation.evaluate import evaluate, write_result
        from mimic.policies import load

        run_dir = Path(run["run_dir"])
        policy = load(trained.run_dir)
        t_eval = time.perf_counter()
        metrics: dict[str, dict[str, float]] = {}
        robot: dict[str, dict[str, Any]] = {}
        for split in run["splits"]:
            res = evaluate(policy, dataset, split, robot=True if run.get("robot") else None)
            write_result(res, run_dir / f"metrics_{split}.json")
            metrics[split] = res.metrics
            if res.robot is not None:
                robot[split] = robot_headline(res.robot.summary)
        eval_seconds = time.perf_counter() - t_eval
        wall, cpu = clock.lap()
        result: RunResult = {
            "status": "ok",
            "run_id": run["run_id"],
            "group": run["group"],
            "dataset": run["dataset"],
            "dataset_path": str(run["dataset_path"]),
            "dataset_id": dataset.dataset_id,
            "settings": _resolved(run["settings"], policy.info),
            "threads": run.get("threads", 1),
            "train_seconds": float(trained.train_seconds),
            "final_train_loss": _float(trained.final_train_loss),
            "final_val_loss": _float(trained.final_val_loss),
            "trained_epochs": int(trained.epochs),
            "best_epoch": int(getattr(trained, "best_epoch", 0) or trained.epochs),
            "eval_seconds": eval_seconds,
            "wall_seconds": wall,
            "cpu_seconds": cpu,
            "snapshot_of": snapshot_of,
            "worker": where,
            "metrics": metrics,
            "robot": robot,
            "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        }
        write_json_atomic(run_dir / RESULT, result)
        return result
    except Exception as exc:  # this run fails; the task's other runs go on
        return failure(run, exc, wall_seconds=clock.lap()[0])


def _resolved(settings: dict[str, Any], info: RunInfo) -> dict[str, Any]:
    """The settings as training used them: defaults left open in the spec (e.g. ``lr = None``:
    the architecture's default) are taken from the run's run.json hyperparameters."""
    used = info.get("hyperparameters", {})
    out = {k: used.get(k, v) if v is None else v for k, v in settings.items()}
    if isinstance(used.get("arch"), dict):  # the architecture's settings with their defaults
        out = {k: v for k, v in out.items() if not k.startswith("arch.")}
        out["arch"] = used["arch"]
    return out


def _float(v: Any) -> float | None:
    return None if v is None else float(v)


def failure(
    run: dict[str, Any], exc: BaseException, wall_seconds: float | None = None
) -> RunFailure:
    """The failure record of one run (a task's run dict), also written to its error.json."""
    record: RunFailure = {
        "status": "failed",
        "run_id": run["run_id"],
        "group": run["group"],
        "dataset": run["dataset"],
        "settings": run["settings"],
        "error": f"{type(exc).__name__}: {exc}",
    }
    if wall_seconds is not None:
        record["wall_seconds"] = wall_seconds
    try:
        write_json_atomic(Path(run["run_dir"]) / ERROR, record)
    except OSError:
        pass
    return record


def task_failure(task: dict[str, Any], exc: BaseException) -> list[RunRecord]:
    """Results of a task whose worker died: runs it finished before (result.json) stay ok."""
    out: list[RunRecord] = []
    for r in task["runs"]:
        res = read_result(r["run_dir"])
        out.append(res if res is not None else failure(r, exc))
    return out

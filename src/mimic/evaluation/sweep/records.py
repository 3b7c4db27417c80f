"""The records a sweep keeps per run, as mypy checks them: ``result.json`` of a finished run
(:class:`RunResult`, written last and atomically: the run is complete once it exists) and
``error.json`` of a failed one (:class:`RunFailure`). A backend returns one of them per run of a
training task (:data:`RunRecord`); the results table has one row per record."""

from __future__ import annotations

from typing import Any, Literal, TypeAlias, TypedDict


class _RunResultKeys(TypedDict):
    status: Literal["ok"]
    run_id: str
    group: str
    dataset: str  # the spec's dataset name
    dataset_path: str
    dataset_id: str
    settings: dict[str, Any]  # as training used them (defaults resolved from run.json)
    threads: int
    train_seconds: float  # training time up to this run's epoch count
    final_train_loss: float | None
    final_val_loss: float | None
    trained_epochs: int
    best_epoch: int
    eval_seconds: float
    wall_seconds: float
    cpu_seconds: float
    snapshot_of: str | None  # the run whose training wrote this one as a snapshot
    worker: dict[str, Any]  # host, pid, ray_node
    metrics: dict[str, dict[str, float]]  # split -> metrics.json keys
    robot: dict[str, dict[str, Any]]  # split -> the robot chain's headline figures
    finished: str  # ISO 8601 UTC


class RunResult(_RunResultKeys, total=False):
    """``result.json`` of a finished run; ``skipped`` marks one a resumed sweep found done."""

    skipped: bool


class _RunFailureKeys(TypedDict):
    status: Literal["failed"]
    run_id: str
    group: str
    dataset: str
    settings: dict[str, Any]  # as the spec gave them
    error: str  # "ExceptionType: message"


class RunFailure(_RunFailureKeys, total=False):
    """``error.json`` of a failed run; ``wall_seconds`` when it failed after starting."""

    wall_seconds: float


#: What a sweep knows of one run.
RunRecord: TypeAlias = RunResult | RunFailure

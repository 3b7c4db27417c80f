"""run.json as a typed record (checked by mypy where training writes it and where a run is
loaded and rolled out); torch-free, below ``checkpoint``, ``training`` and ``rollout``."""

from __future__ import annotations

from typing import Any, TypedDict


class RolloutDefaults(TypedDict):
    """What a rollout uses when not told: the mean start orientation (qx, qy, qz, qw), the
    longest training demonstration's steps, and the training targets' box (m, per axis)."""

    start_orientation: list[float]
    steps: int
    target_min: list[float]
    target_max: list[float]


class TrainingRecord(TypedDict):
    """run.json ``training``: time, losses, the shipped epoch and where and how it trained."""

    seconds: float
    seconds_per_epoch: float
    epochs: int
    stopped_early: bool
    final_train_loss: float
    final_val_loss: float | None
    selected_by: str
    best_epoch: int
    best_score: float | None
    device: str
    precision: str
    threads: int
    physics: dict[str, Any] | None
    finished: str  # ISO 8601, UTC


class _RunKeys(TypedDict):
    """The keys run.json has from the start of a run."""

    format: str
    format_version: int
    mimic_version: str
    torch_version: str
    architecture: str
    hyperparameters: dict[str, Any]  # TrainConfig's keys, the architecture defaults filled in
    inputs: list[str]
    outputs: list[str]
    normalization: dict[str, Any]
    dataset_id: str
    dataset_path: str
    rate_hz: float
    train_demos: list[str]
    val_demos: list[str]
    rollout_defaults: RolloutDefaults
    device: str


class RunInfo(_RunKeys, total=False):
    """run.json of a policy run (``Policy.info``); ``training`` is written when training ends
    (a run.json that :func:`mimic.policies.checkpoint.read_run_info` accepts may lack keys a
    newer mimic writes: readers use ``.get`` for those)."""

    training: TrainingRecord
    dataset_path_from_run: str  # the dataset relative to the run folder (dataset.run_dataset_path)

"""Evaluate a policy on a dataset split (paper Section 5.5): roll it out from every demonstration's
initial state for as many steps as the demonstration has (Eq. 17–18) and compare (Eq. 19–25).

All demonstrations of the split run as one batch: the rollout is as long as the longest
demonstration and each trajectory is then cut to its own demonstration's length, so the cost is
one batched rollout instead of one per demonstration.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from mimic.dataset import Dataset, DemoInfo, load_dataset
from mimic.errors import DatasetError, MimicError
from mimic.evaluation.ballistics import GRAVITY, trajectory_landing
from mimic.evaluation.metrics import global_metrics, stepwise_metrics
from mimic.features import FEATURES
from mimic.io_utils import atomic_path, write_json_atomic

#: The keys of metrics.json, in this order (issue 5).
METRIC_KEYS: tuple[str, ...] = (
    "pearson",
    "cosine",
    "euclidean_global",
    "manhattan_global",
    "euclidean_mean",
    "manhattan_mean",
    "position_error",
    "rotation_error",
    "release_error",
    "release_cross_entropy",
    "release_rate",
    "throw_error",
    "throw_error_released",
)


class RolloutPolicy(Protocol):
    """What evaluation needs from a policy (``mimic.policies.load`` returns one)."""

    def rollout(self, initial: np.ndarray, steps: int) -> np.ndarray: ...


@dataclass
class EvalResult:
    """Metrics of one policy on one split.

    ``metrics`` has exactly METRIC_KEYS (``throw_error`` is ``inf`` when some rollout never
    releases; it is written as null in JSON); ``per_demo`` has one row per demonstration.
    """

    metrics: dict[str, float]
    per_demo: pd.DataFrame
    split: str = "val"
    n_demos: int = 0
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


def plane_height(dataset: Dataset, demo: DemoInfo) -> float:
    """Target plane height in the demo's relative frame: ``config.target.plane_z − origin_z``."""
    try:
        plane_z = float(dataset.meta["config"]["target"]["plane_z"])
    except (KeyError, TypeError, ValueError):
        raise DatasetError(
            f"{dataset.path}: dataset.json config has no target.plane_z "
            "(needed for the throw error)"
        ) from None
    if demo.origin is None or len(demo.origin) != 3:
        raise DatasetError(f"{dataset.path}: demo {demo.id} has no origin (motion start position)")
    return plane_z - float(demo.origin[2])


def batched_rollout(policy: RolloutPolicy, sequences: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Roll out from each sequence's initial state in one batch, padded to the longest sequence;
    return one trajectory per sequence cut to that sequence's length."""
    if not sequences:
        return []
    lengths = [len(s) for s in sequences]
    if min(lengths) < 1:
        raise DatasetError("a demonstration has no steps")
    initial = np.stack([np.asarray(s[0], dtype=np.float64) for s in sequences])
    steps = max(lengths) - 1
    out = np.asarray(policy.rollout(initial, steps), dtype=np.float64)
    expected = (len(sequences), steps + 1, len(FEATURES))
    if out.shape != expected:
        raise MimicError(f"policy rollout returned shape {out.shape}, expected {expected}")
    return [out[i, :n] for i, n in enumerate(lengths)]


def evaluate(
    policy: RolloutPolicy | str | os.PathLike[str],
    dataset: Dataset | str | os.PathLike[str],
    split: str = "val",
    *,
    gravity: float = GRAVITY,
) -> EvalResult:
    """Evaluate ``policy`` (a loaded policy or a run folder) on ``split`` ("train", "val", "all")
    of ``dataset`` (loaded or a folder). See the module docstring and ``METRIC_KEYS``.

    Throw metrics (Eq. 21–25): ``throw_error`` is the mean landing distance over all demos, ``inf``
    if any rollout never releases (or its throw never reaches the plane); ``release_rate`` the share
    of rollouts that release within their demonstration's length; ``throw_error_released`` the mean
    over those that do (NaN if none does). A demo whose own release never reaches the plane has no
    landing point and is left out of the throw means.
    """
    started = time.perf_counter()
    if isinstance(policy, (str, os.PathLike)):
        from mimic.policies import load

        policy = load(policy)
    if not isinstance(dataset, Dataset):
        dataset = load_dataset(dataset)
    if split not in ("train", "val", "all"):
        raise MimicError(f"split must be train, val or all, not {split!r}")
    demos = dataset.kept(split)
    if not demos:
        raise DatasetError(f"{dataset.path}: no kept demonstrations in split {split!r}")
    seqs = [dataset.sequence(d.id) for d in demos]
    planes = [plane_height(dataset, d) for d in demos]
    rollouts = batched_rollout(policy, seqs)

    metrics: dict[str, float] = {}
    metrics.update(global_metrics(seqs, rollouts))
    stepwise, per_demo_errors = stepwise_metrics(seqs, rollouts)
    metrics.update(stepwise)

    rows = []
    for demo, seq, roll, plane, errs in zip(
        demos, seqs, rollouts, planes, per_demo_errors, strict=True
    ):
        r_demo, land_demo = trajectory_landing(seq, plane, gravity)
        r_roll, land_roll = trajectory_landing(roll, plane, gravity)
        if not np.all(np.isfinite(land_demo)):
            err = float("nan")
        elif not np.all(np.isfinite(land_roll)):
            err = float("inf")
        else:
            err = float(np.linalg.norm(land_demo - land_roll))
        rows.append(
            {
                "demo": demo.id,
                "n_steps": len(seq),
                **errs.means(),
                "released": r_roll is not None,
                "release_step_demo": -1 if r_demo is None else r_demo,
                "release_step_rollout": -1 if r_roll is None else r_roll,
                "plane_z": plane,
                "landing_demo_x": land_demo[0],
                "landing_demo_y": land_demo[1],
                "landing_rollout_x": land_roll[0],
                "landing_rollout_y": land_roll[1],
                "throw_error": err,
            }
        )
    per_demo = pd.DataFrame(rows)
    metrics.update(_throw_summary(per_demo))
    metrics = {k: float(metrics[k]) for k in METRIC_KEYS}
    return EvalResult(
        metrics=metrics,
        per_demo=per_demo,
        split=split,
        n_demos=len(demos),
        seconds=time.perf_counter() - started,
        info={"dataset": str(dataset.path), "dataset_id": dataset.dataset_id},
    )


def _throw_summary(per_demo: pd.DataFrame) -> dict[str, float]:
    """release_rate, throw_error (inf if any rollout misses the plane) and throw_error_released."""
    released = per_demo["released"].to_numpy(dtype=bool)
    err = per_demo["throw_error"].to_numpy(dtype=np.float64)
    valid = ~np.isnan(err)  # demos with a landing point of their own
    rate = float(released.mean())
    if not valid.any():
        return {"release_rate": rate, "throw_error": np.nan, "throw_error_released": np.nan}
    total = float(np.inf) if np.isinf(err[valid]).any() else float(err[valid].mean())
    sel = valid & released
    rel = float(err[sel].mean()) if sel.any() else float("nan")
    return {"release_rate": rate, "throw_error": total, "throw_error_released": rel}


def per_demo_path(metrics_path: str | os.PathLike[str]) -> Path:
    """Where the per-demo CSV goes beside ``metrics.json``: ``<stem>_per_demo.csv``."""
    p = Path(metrics_path)
    return p.with_name(f"{p.stem}_per_demo.csv")


def write_result(result: EvalResult, out: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``metrics.json`` (exactly METRIC_KEYS; inf/NaN as null) and the per-demo CSV beside
    it, both atomically. Returns both paths."""
    out = Path(out)
    csv = per_demo_path(out)
    with atomic_path(csv) as tmp:
        result.per_demo.to_csv(tmp, index=False)
    write_json_atomic(out, {k: result.metrics[k] for k in METRIC_KEYS})
    return out, csv

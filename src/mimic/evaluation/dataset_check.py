"""Is this dataset split the one a run can be evaluated on? (``mimic evaluate``, issue 21).

run.json records the id of the dataset the run was trained on (``dataset_id``), where it was
(``dataset_path``) and the ids of its training and validation demonstrations (``train_demos``,
``val_demos``). The dataset id is a hash of the features and the pre-processing config; the
split is checked against the recorded demo ids, so a dataset re-preprocessed with another split
(the same demos, other ``val`` ones) cannot pass its training demos off as validation metrics.

- The run's own dataset and split: evaluated, and said so.
- A ``val`` (or ``train``) split holding demos recorded on the run's other side (validation
  demos that the run trained on): refused, a :class:`~mimic.errors.DatasetError` saying how many
  and which; ``--split all`` evaluates every demo without claiming a split.
- Another dataset whose demos the run never saw: evaluated with a warning naming both ids (a
  policy tried on another session is a legitimate question, but the numbers are not the run's
  validation metrics).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from mimic.dataset import Dataset
from mimic.errors import DatasetError

#: The other side of a split: a demo of ``split`` that the run recorded here is misplaced.
_OTHER = {"val": "train_demos", "train": "val_demos"}


@dataclass
class DatasetCheck:
    """What ``evaluate`` used (``note``, one line) and what it should warn about."""

    note: str
    same_dataset: bool | None  # None: the run records no dataset id
    warnings: list[str] = field(default_factory=list)


def _ids(info: Mapping[str, Any], key: str) -> set[str] | None:
    value = info.get(key)
    if not isinstance(value, list):
        return None
    return {str(v) for v in value}


def _listing(ids: list[str]) -> str:
    shown = ", ".join(ids[:3])
    return shown + (f" and {len(ids) - 3} more" if len(ids) > 3 else "")


def check_run_dataset(
    info: Mapping[str, Any] | None, dataset: Dataset, split: str, run: str = "the run"
) -> DatasetCheck:
    """Check ``split`` of ``dataset`` against the run's run.json ``info`` (see the module
    docstring); DatasetError when the split holds demos the run recorded on its other side."""
    info = info or {}
    demos = [d.id for d in dataset.kept(split)]
    want = info.get("dataset_id")
    same = None if want is None else str(want) == dataset.dataset_id
    other_key = _OTHER.get(split)
    other = _ids(info, other_key) if other_key else None
    misplaced = [d for d in demos if other is not None and d in other]
    if misplaced:
        side = "training" if split == "val" else "validation"
        raise DatasetError(
            f"{dataset.path}: {len(misplaced)} of its {len(demos)} {split!r} demonstrations "
            f"({_listing(misplaced)}) are {side} demonstrations of {run} (run.json "
            f"{other_key}): the dataset's split is not the run's (re-preprocessed with another "
            f"[split]?), so these would not be {split} metrics; evaluate on the run's dataset "
            f"({info.get('dataset_path', '?')}, id {want}) or with --split all"
        )
    where = f"{dataset.path} (id {dataset.dataset_id})"
    used = f"{split} split: {len(demos)} demos"
    if same is None:
        return DatasetCheck(f"{run} on {where}, {used}; run.json records no dataset id", None)
    if same:
        recorded = _ids(info, f"{split}_demos") if split in _OTHER else None
        agrees = "" if recorded is None else ", as run.json records them"
        return DatasetCheck(f"{run} on its own dataset {where}, {used}{agrees}", True)
    warning = (
        f"{dataset.path}: dataset id {dataset.dataset_id} is not the one {run} was trained on "
        f"({want}, {info.get('dataset_path', '?')}): these are metrics on another dataset's "
        f"{split!r} split, not the run's {split} metrics"
    )
    return DatasetCheck(f"{run} on another dataset {where}, {used}", False, [warning])
